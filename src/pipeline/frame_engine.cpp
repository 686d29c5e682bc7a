#include "facetween/pipeline/frame_engine.hpp"

#include <optional>

#include <opencv2/imgproc.hpp>

#include "facetween/animate/interpolate.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"

namespace facetween::pipeline {

Image downscaled(const Image& image, int size) {
    Image out(size, size, image.channels);
    cv::Mat target = io::mat_view(out);
    cv::resize(io::mat_view(image), target, target.size(), 0, 0, cv::INTER_AREA);
    return out;
}

namespace {

/// The scene whose textures the frames morph: the albedos for the shadings that light them.
io::Scene albedo_if(io::Scene scene, render::Shading shading) {
    if (shading == render::Shading::photo)
        return scene;
    if (!scene.has_albedo())
        fail(ErrorKind::usage,
             "shading {} needs the albedo textures of the light stage (a job run with --no-light "
             "has none)",
             render::shading_name(shading));
    scene.texture_a = std::move(scene.albedo_a);
    scene.texture_b = std::move(scene.albedo_b);
    scene.albedo_a = Image();
    scene.albedo_b = Image();
    return scene;
}

}  // namespace

struct FrameEngine::Impl {
    io::Scene scene;
    MatrixX3i drawn;
    animate::MeshMorph mesh_morph;
    morph::TextureMorph texture_morph;
    std::optional<morph::TextureMorph> playback_morph;

    Impl(io::Scene s, int playback_size, const morph::TextureMorphOptions& options,
         render::Shading shading)
        : scene(albedo_if(std::move(s), shading)),
          mesh_morph(scene.a, scene.b, scene.triangles),
          texture_morph(scene.texture_a, scene.texture_b, scene.uv_landmarks_a,
                        scene.uv_landmarks_b, options, io::part_patch_corners(scene.parts)) {
        if (scene.uvs.rows() != scene.a.rows())
            fail(ErrorKind::usage, "scene: {} uvs for {} vertices", scene.uvs.rows(),
                 scene.a.rows());
        drawn = io::drawn_triangles(scene);
        const int full = scene.texture_a.width;
        if (playback_size > 0 && playback_size < full && scene.texture_a.height == full) {
            playback_morph.emplace(downscaled(scene.texture_a, playback_size),
                                   downscaled(scene.texture_b, playback_size), scene.uv_landmarks_a,
                                   scene.uv_landmarks_b, options,
                                   io::part_patch_corners(scene.parts));
        }
    }

    const morph::TextureMorph& morph_for(TextureDetail detail) const {
        return detail == TextureDetail::playback && playback_morph ? *playback_morph
                                                                   : texture_morph;
    }
};

FrameEngine::FrameEngine(io::Scene scene, int playback_texture_size,
                         const morph::TextureMorphOptions& texture_morph, render::Shading shading)
    : impl_(std::make_unique<Impl>(std::move(scene), playback_texture_size, texture_morph,
                                   shading)) {}

FrameEngine::~FrameEngine() = default;
FrameEngine::FrameEngine(FrameEngine&&) noexcept = default;
FrameEngine& FrameEngine::operator=(FrameEngine&&) noexcept = default;

void FrameEngine::mesh(float t, MatrixX3f& vertices, MatrixX3f& normals) const {
    const Eigen::Index n = vertex_count();
    if (vertices.rows() != n)
        vertices.resize(n, 3);
    if (normals.rows() != n)
        normals.resize(n, 3);
    impl_->mesh_morph.evaluate(t, vertices, normals);
}

void FrameEngine::vertices(float t, MatrixX3f& vertices) const {
    if (vertices.rows() != vertex_count())
        vertices.resize(vertex_count(), 3);
    animate::interpolate_vertices(impl_->mesh_morph.a(), impl_->mesh_morph.b(), t, vertices);
}

void FrameEngine::texture(float t, Image& texture, TextureDetail detail) const {
    const int size = texture_size(detail);
    if (texture.width != size || texture.height != size || texture.channels != 3)
        texture = Image(size, size, 3);
    impl_->morph_for(detail).frame(t, texture);
}

void FrameEngine::frame(float t, Frame& frame, TextureDetail detail) const {
    frame.t = t;
    texture(t, frame.texture, detail);
    mesh(t, frame.vertices, frame.normals);
}

void FrameEngine::set_topology(render::Renderer& renderer) const {
    renderer.set_topology(impl_->drawn, impl_->scene.uvs);
}

void FrameEngine::render(render::Renderer& renderer, const Frame& frame, const render::View& view,
                         Image& out) const {
    Image* const outs[] = {&out};
    render(renderer, frame, std::span<const render::View>(&view, 1), outs);
}

// The photos' lights go with every frame; the renderer reads them for relit shading only.
void FrameEngine::render(render::Renderer& renderer, const Frame& frame,
                         std::span<const render::View> views, std::span<Image* const> out) const {
    if (views.size() != out.size())
        fail(ErrorKind::internal, "render: {} views for {} images", views.size(), out.size());
    if (views.empty())
        return;
    const io::Scene& scene = impl_->scene;
    const render::PhotoLights lights{scene.lights, scene.light_frames, frame.t};
    renderer.set_texture(frame.texture);
    for (std::size_t v = 0; v < views.size(); ++v)
        renderer.render(frame.vertices, frame.normals, views[v], scene.framing, *out[v], &lights);
}

void FrameEngine::render(render::Renderer& renderer, const Frame& frame, const PhotoCamera& camera,
                         float light_mix, Image& out) const {
    const io::Scene& scene = impl_->scene;
    const render::PhotoLights lights{scene.lights, scene.light_frames, light_mix};
    renderer.set_texture(frame.texture);
    renderer.render(frame.vertices, frame.normals, camera, out, &lights);
}

const io::Scene& FrameEngine::scene() const noexcept {
    return impl_->scene;
}
const MatrixX3i& FrameEngine::drawn_triangles() const noexcept {
    return impl_->drawn;
}
const render::Framing& FrameEngine::framing() const noexcept {
    return impl_->scene.framing;
}
Eigen::Index FrameEngine::vertex_count() const noexcept {
    return impl_->mesh_morph.vertex_count();
}
int FrameEngine::texture_size(TextureDetail detail) const noexcept {
    return detail == TextureDetail::playback && impl_->playback_morph
               ? impl_->playback_morph->warp().width()
               : impl_->scene.texture_a.width;
}

}  // namespace facetween::pipeline
