#pragma once
// The face at t, made in one place for the job's frames, the benchmarks and the viewer: the
// mesh morph with its normals, the texture morph (optionally also a smaller one for frames that
// pass by), and the topology that is drawn (io::drawn_triangles: the skin, the mouth cap or the
// mouth part, the eyes).
// [paper: Interpolation of Mesh Coordinates, Morphed Texture Images.]

#include <memory>
#include <span>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/render/framing.hpp"
#include "facetween/render/renderer.hpp"

namespace facetween::pipeline {

/// The buffers of one frame: filled by FrameEngine, reused from frame to frame.
struct Frame {
    MatrixX3f vertices, normals;  ///< #V x 3
    Image texture;                ///< the morphed texture (full or playback size)
    float t = 0;                  ///< where in the morph (set by FrameEngine::frame): relit's mix
};

/// Which texture morph a frame gets.
enum class TextureDetail {
    full,      ///< the scene's texture size
    playback,  ///< the playback size given to the engine (the full one when there is none)
};

class FrameEngine {
public:
    /// `playback_texture_size`: also a texture morph at this size (texels, square), made from the
    /// textures area-averaged down, for frames that pass by; 0, or not smaller than the scene's
    /// textures, for none. Error(usage) for a scene whose textures, landmarks or topology
    /// disagree (see morph::TextureMorph, animate::MeshMorph). `shading` other than photo morphs
    /// the scene's albedos instead of its textures (they become the engine's scene textures;
    /// Error(usage) when the scene has none), and render() gives the renderer the scene's lights
    /// at each frame's t for relit shading.
    explicit FrameEngine(io::Scene scene, int playback_texture_size = 0,
                         const morph::TextureMorphOptions& texture_morph = {},
                         render::Shading shading = render::Shading::photo);
    ~FrameEngine();
    FrameEngine(FrameEngine&&) noexcept;
    FrameEngine& operator=(FrameEngine&&) noexcept;

    /// The mesh at t: vertices (1 - t) a + t b and their normals. Resizes the buffers if needed.
    void mesh(float t, MatrixX3f& vertices, MatrixX3f& normals) const;
    /// The vertices at t alone (no normals).
    void vertices(float t, MatrixX3f& vertices) const;
    /// The texture at t, of the size `detail` asks for. Resizes `texture` if needed.
    void texture(float t, Image& texture, TextureDetail detail = TextureDetail::full) const;
    /// mesh() and texture() together.
    void frame(float t, Frame& frame, TextureDetail detail = TextureDetail::full) const;

    /// Sets `renderer`'s topology to drawn_triangles() and the scene's uvs.
    void set_topology(render::Renderer& renderer) const;
    /// Uploads frame.texture and renders frame's mesh in `view` into `out`.
    void render(render::Renderer& renderer, const Frame& frame, const render::View& view,
                Image& out) const;
    /// Uploads frame.texture once and renders frame's mesh in views[i] into *out[i] (the two
    /// spans of one size).
    void render(render::Renderer& renderer, const Frame& frame, std::span<const render::View> views,
                std::span<Image* const> out) const;

    /// Uploads frame.texture and renders frame's mesh through a photo's camera into `out` (see
    /// render::Renderer), relit shading under the photos' lights mixed by `light_mix` (0: photo
    /// A's, 1: photo B's) instead of the frame's t.
    void render(render::Renderer& renderer, const Frame& frame, const PhotoCamera& camera,
                float light_mix, Image& out) const;

    const io::Scene& scene() const noexcept;
    /// io::drawn_triangles(scene()) (normals come from the scene.s triangles: not the cap).
    const MatrixX3i& drawn_triangles() const noexcept;
    /// The framing of both end meshes, for every frame.
    const render::Framing& framing() const noexcept;
    Eigen::Index vertex_count() const noexcept;
    /// The texture size `detail` gives.
    int texture_size(TextureDetail detail) const noexcept;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// `image` resampled to size x size (area averaging).
Image downscaled(const Image& image, int size);

}  // namespace facetween::pipeline
