#include "facetween/render/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include "egl_context.hpp"
#include "facetween/render/face_drawer.hpp"
#include "gl.hpp"

namespace facetween::render {

using detail::check_gl;

struct Renderer::State {
    RenderOptions options;
    detail::EglContext egl;
    std::optional<FaceDrawer> drawer;
    std::string gl_renderer;
    int samples = 1;
    // Multisampled target (when samples > 1) resolved into a single-sample one, read back.
    GLuint msaa_framebuffer = 0, msaa_colour = 0, msaa_depth = 0;
    GLuint resolve_framebuffer = 0, resolve_colour = 0, resolve_depth = 0;

    explicit State(const RenderOptions& o) : options(o) {}
};

namespace {

void attach_renderbuffers(GLuint framebuffer, GLuint colour, GLuint depth, int samples, int width,
                          int height) {
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer);
    glBindRenderbuffer(GL_RENDERBUFFER, colour);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour);
    if (depth) {
        glBindRenderbuffer(GL_RENDERBUFFER, depth);
        glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, width,
                                         height);
        glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
    }
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
        fail(ErrorKind::internal, "the {} x {} framebuffer ({} samples) is incomplete (0x{:04x})",
             width, height, samples, status);
    }
}

}  // namespace

Renderer::Renderer(const RenderOptions& options) {
    options.validate();
    state_ = std::make_unique<State>(options);
    State& s = *state_;
    const detail::EglContext::Scope current(s.egl);
    const char* name = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    s.gl_renderer = name ? name : "unknown";
    s.drawer.emplace();

    GLint max_samples = 1;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    s.samples = std::clamp(options.samples, 1, std::max(1, static_cast<int>(max_samples)));

    const int w = options.width, h = options.height;
    glGenFramebuffers(1, &s.resolve_framebuffer);
    glGenRenderbuffers(1, &s.resolve_colour);
    if (s.samples > 1) {
        glGenFramebuffers(1, &s.msaa_framebuffer);
        glGenRenderbuffers(1, &s.msaa_colour);
        glGenRenderbuffers(1, &s.msaa_depth);
        attach_renderbuffers(s.msaa_framebuffer, s.msaa_colour, s.msaa_depth, s.samples, w, h);
        attach_renderbuffers(s.resolve_framebuffer, s.resolve_colour, 0, 0, w, h);
    } else {
        glGenRenderbuffers(1, &s.resolve_depth);
        attach_renderbuffers(s.resolve_framebuffer, s.resolve_colour, s.resolve_depth, 0, w, h);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    check_gl("creating the framebuffers");
}

Renderer::~Renderer() {
    if (!state_)
        return;
    State& s = *state_;
    try {
        const detail::EglContext::Scope current(s.egl);
        s.drawer.reset();
        const GLuint framebuffers[] = {s.msaa_framebuffer, s.resolve_framebuffer};
        const GLuint renderbuffers[] = {s.msaa_colour, s.msaa_depth, s.resolve_colour,
                                        s.resolve_depth};
        glDeleteFramebuffers(2, framebuffers);
        glDeleteRenderbuffers(4, renderbuffers);
    } catch (const Error&) {
        // In use elsewhere or gone: its objects go with the context.
    }
}

void Renderer::set_topology(const MatrixX3i& triangles, const MatrixX2f& uvs) {
    const detail::EglContext::Scope current(state_->egl);
    state_->drawer->set_topology(triangles, uvs);
}

void Renderer::set_texture(const Image& texture) {
    const detail::EglContext::Scope current(state_->egl);
    state_->drawer->set_texture(texture, state_->options.mipmaps);
}

void Renderer::render(const MatrixX3f& vertices, const MatrixX3f& normals, const View& view,
                      const Framing& framing, Image& out, const PhotoLights* lights) {
    if (view.photo)
        fail(ErrorKind::internal, "render: the photo view needs the photo's camera");
    const RenderOptions& o = state_->options;
    // Drawn upside down so that glReadPixels (bottom row first) delivers rows top first.
    draw_and_read(vertices, normals, view_from_model(view, framing),
                  clip_from_view(framing, o.width, o.height, true), out, lights);
}

void Renderer::render(const MatrixX3f& vertices, const MatrixX3f& normals,
                      const PhotoCamera& camera, Image& out, const PhotoLights* lights) {
    const RenderOptions& o = state_->options;
    Eigen::Matrix4f view = Eigen::Matrix4f::Identity();
    view.topLeftCorner<3, 3>() = camera.rotation;
    // The camera's homogeneous pixel (x w, y w, depth w, w) of a camera-frame point Y, w = 1 -
    // inverse_distance * Y.z (core/camera.hpp), then pixels to clip space. Image row y is drawn
    // at window row y, so the readback (bottom row first) delivers rows top first.
    const float s = camera.scale, k = camera.inverse_distance;
    const Eigen::Vector2f c = camera.principal_point, t = camera.translation;
    Eigen::Matrix4f pixel;
    pixel << s, 0, -c.x() * k, t.x(),  //
        0, -s, -c.y() * k, t.y(),      //
        0, 0, s, 0,                    //
        0, 0, -k, 1;
    // Depth (larger = closer) into [-1, 1] over what this frame holds, with room to spare.
    float depth = 1e-3f;
    for (Eigen::Index i = 0; i < vertices.rows(); ++i)
        depth = std::max(depth, std::abs(camera.project(vertices.row(i).transpose()).z()));
    Eigen::Matrix4f clip = Eigen::Matrix4f::Zero();
    clip(0, 0) = 2.0f / float(o.width);
    clip(0, 3) = 1.0f / float(o.width) - 1.0f;
    clip(1, 1) = 2.0f / float(o.height);
    clip(1, 3) = 1.0f / float(o.height) - 1.0f;
    clip(2, 2) = -1.0f / (2.0f * depth);
    clip(3, 3) = 1.0f;
    draw_and_read(vertices, normals, view, clip * pixel, out, lights);
}

void Renderer::draw_and_read(const MatrixX3f& vertices, const MatrixX3f& normals,
                             const Eigen::Matrix4f& view_from_model,
                             const Eigen::Matrix4f& clip_from_view, Image& out,
                             const PhotoLights* lights) {
    State& s = *state_;
    const RenderOptions& o = s.options;
    const detail::EglContext::Scope current(s.egl);
    const int channels = o.transparent ? 4 : 3;
    if (out.width != o.width || out.height != o.height || out.channels != channels ||
        out.pixels.size() != static_cast<std::size_t>(o.width) * o.height * channels) {
        out = Image(o.width, o.height, channels);
    }

    const GLuint draw_framebuffer = s.samples > 1 ? s.msaa_framebuffer : s.resolve_framebuffer;
    glBindFramebuffer(GL_FRAMEBUFFER, draw_framebuffer);
    glViewport(0, 0, o.width, o.height);
    // Transparent frames clear to (0, 0, 0, 0): edge pixels then resolve to premultiplied
    // colour, which is turned into straight alpha after the readback.
    if (o.transparent)
        glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
    else
        glClearColor(o.background[0], o.background[1], o.background[2], 1.0f);
    glClearDepth(1.0);
    glDepthMask(GL_TRUE);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);

    s.drawer->draw(vertices, normals, view_from_model, clip_from_view, o, true, lights);

    if (s.samples > 1) {
        glBindFramebuffer(GL_READ_FRAMEBUFFER, s.msaa_framebuffer);
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, s.resolve_framebuffer);
        glBlitFramebuffer(0, 0, o.width, o.height, 0, 0, o.width, o.height, GL_COLOR_BUFFER_BIT,
                          GL_NEAREST);
    }
    glBindFramebuffer(GL_READ_FRAMEBUFFER, s.resolve_framebuffer);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, o.width, o.height, o.transparent ? GL_RGBA : GL_RGB, GL_UNSIGNED_BYTE,
                 out.pixels.data());
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    check_gl("render");

    if (o.transparent) {
        // Premultiplied -> straight alpha, and the background colour under partial coverage.
        std::uint8_t* p = out.pixels.data();
        const std::size_t count = out.pixels.size() / 4;
        for (std::size_t i = 0; i < count; ++i, p += 4) {
            const unsigned a = p[3];
            if (a == 0 || a == 255)
                continue;
            for (int c = 0; c < 3; ++c)
                p[c] = static_cast<std::uint8_t>(std::min(255u, (p[c] * 255u + a / 2) / a));
        }
    }
}

const RenderOptions& Renderer::options() const noexcept {
    return state_->options;
}
const char* Renderer::gl_renderer() const noexcept {
    return state_->gl_renderer.c_str();
}
const char* Renderer::egl_platform() const noexcept {
    return state_->egl.platform().c_str();
}

}  // namespace facetween::render
