#pragma once
// The offscreen renderer (paper: Results): OpenGL 3.3 core through EGL with no display (Mesa's
// llvmpipe on a CPU-only machine, the GPU driver where there is one), multisampled, read back
// into the caller's image.

#include <memory>

#include "facetween/core/camera.hpp"
#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/render/framing.hpp"
#include "facetween/render/options.hpp"

namespace facetween::render {

/// Renders frames of one face model offscreen. Owns an EGL context: the EGL platforms tried are
/// surfaceless (EGL_PLATFORM_SURFACELESS_MESA), then each EGL device (EGL_EXT_platform_device),
/// then the default display; a software rasteriser (llvmpipe) is taken only when no platform
/// gives a hardware one. The environment variable FACETWEEN_EGL_PLATFORM, a comma-separated
/// list of "surfaceless", "device", "default" (or "none" for no platform at all, to exercise the
/// failure path), replaces that order. Each call makes the context current on the calling thread
/// and restores the previously current one at the end, so a renderer may move between threads
/// (one call at a time) and does not disturb a window's context.
class Renderer {
public:
    /// Validates options (Error(usage)) and creates the context, framebuffers and shaders.
    /// Throws Error(internal) with one line naming what was tried when no EGL display or
    /// OpenGL 3.3 core context can be made (no EGL library, no driver, no display).
    explicit Renderer(const RenderOptions& options = {});
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    /// Once per model: triangles #F x 3, uvs #V x 2 (image convention), see FaceDrawer.
    void set_topology(const MatrixX3i& triangles, const MatrixX2f& uvs);
    /// The diffuse texture (RGB, RGBA or grey), e.g. the texture morph's frame; reuses the GL
    /// texture object, so it can change every frame.
    void set_texture(const Image& texture);

    /// Renders vertices and normals (#V x 3, as in set_topology) seen from `view` with the
    /// camera of `framing` into `out`: width x height, RGB, or RGBA when options.transparent,
    /// rows top first. `out` is reshaped only when its size or channels differ (so a reused
    /// buffer costs no allocation). `lights`: the photos' lights, for Shading::relit.
    /// Throws Error(internal) on mismatched rows, relit shading without lights or a GL failure.
    void render(const MatrixX3f& vertices, const MatrixX3f& normals, const View& view,
                const Framing& framing, Image& out, const PhotoLights* lights = nullptr);

    /// The same through a photo's camera (core/camera.hpp: scaled orthographic or pinhole):
    /// `out` is the photo's picture plane at the options' width x height (pixel (0, 0) the centre
    /// of its top-left pixel), depth-tested, the normals in the camera's frame for the Phong and
    /// studio lights. Render RGBA (options.transparent) to composite it over the photo.
    void render(const MatrixX3f& vertices, const MatrixX3f& normals, const PhotoCamera& camera,
                Image& out, const PhotoLights* lights = nullptr);

    const RenderOptions& options() const noexcept;
    /// The GL_RENDERER string of the context ("llvmpipe (LLVM 15.0.6, 256 bits)", a GPU name).
    const char* gl_renderer() const noexcept;
    /// The EGL platform that gave the context: "surfaceless", "device" or "default".
    const char* egl_platform() const noexcept;

private:
    void draw_and_read(const MatrixX3f& vertices, const MatrixX3f& normals,
                       const Eigen::Matrix4f& view_from_model, const Eigen::Matrix4f& clip_from_view,
                       Image& out, const PhotoLights* lights);
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace facetween::render
