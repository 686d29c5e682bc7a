#pragma once
// Rendering options (paper: Results: Phong shading with one frontal light).

#include <array>
#include <string>

#include <Eigen/Core>

#include "facetween/core/light.hpp"

namespace facetween::render {

/// How the face is lit.
enum class Shading {
    /// The photos' textures (their light baked in) under the Phong light below: the paper's
    /// shading.
    photo,
    /// The albedo under each photo's estimated light (texture/light.hpp), turning from photo
    /// A's light to photo B's with t: looks like the photos, and the light stays with the head
    /// in the side view. Needs PhotoLights and albedo textures.
    relit,
    /// The albedo under a neutral studio rig: a key light from light_direction with a wrapped
    /// diffuse (light bleeding past the terminator as it does through skin), a dim fill from the
    /// other side, a sky ambient, and a soft skin specular (Blinn-Phong with Schlick's Fresnel).
    /// Needs albedo textures.
    studio,
};

/// "photo", "relit", "studio".
const char* shading_name(Shading shading) noexcept;
/// Error(usage) naming the text and the choices for anything else.
Shading parse_shading(const std::string& text);

/// The lights of Shading::relit for one frame: each photo's light in its camera frame and that
/// frame's rotation from model space (io::Scene::lights, light_frames), and how far from photo
/// A's light to photo B's the frame is (t, 0..1).
struct PhotoLights {
    std::array<ShLight, 2> lights;
    std::array<Eigen::Matrix3f, 2> frames{Eigen::Matrix3f::Identity(), Eigen::Matrix3f::Identity()};
    float mix = 0;
    /// The shading's floor, as the light stage divided it out (texture::LightOptions).
    float floor = 0.12f;
};

/// How frames are shaded and sized. Phong per fragment: colour = texture * (ambient + diffuse *
/// max(n.l, 0)) + specular * max(r.v, 0)^shininess, with the texture as the diffuse colour and a
/// white highlight.
struct RenderOptions {
    int width = 512;   ///< pixels, 1 .. 8192
    int height = 512;  ///< pixels, 1 .. 8192
    /// Towards the light, in view space (x right, y up, +z towards the camera): {0, 0, 1} is a
    /// frontal light that turns with the camera. Normalised when used; must not be zero.
    Eigen::Vector3f light_direction{0.0f, 0.0f, 1.0f};
    float ambient = 0.25f;    ///< >= 0
    float diffuse = 0.80f;    ///< >= 0
    float specular = 0.12f;   ///< >= 0
    float shininess = 24.0f;  ///< Phong exponent, > 0
    /// RGBA in [0, 1] where there is no face.
    std::array<float, 4> background{0.94f, 0.94f, 0.94f, 1.0f};
    /// Frames come out RGBA with alpha 0 off the face (straight, not premultiplied, alpha).
    bool transparent = false;
    /// Multisampling: 1 (off) .. 16 samples per pixel; more than the GL supports is clamped.
    int samples = 4;
    /// Trilinear filtering of the texture (mipmaps rebuilt on every set_texture).
    bool mipmaps = true;
    Shading shading = Shading::photo;

    /// Throws Error(usage) naming the first field out of range.
    void validate() const;
};

}  // namespace facetween::render
