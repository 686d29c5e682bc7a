#pragma once
// Rendering options (paper: Results: Phong shading with one frontal light).

#include <array>

#include <Eigen/Core>

namespace facetween::render {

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

    /// Throws Error(usage) naming the first field out of range.
    void validate() const;
};

}  // namespace facetween::render
