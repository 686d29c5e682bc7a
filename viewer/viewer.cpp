#include "facetween/viewer/viewer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <future>
#include <memory>
#include <numbers>
#include <optional>
#include <string>

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/in_photo.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/face_drawer.hpp"

namespace facetween::viewer {
namespace {
using Clock = std::chrono::steady_clock;

constexpr const char* offscreen_hint = "use 'facetween morph' for offscreen output";

std::string glfw_error_text;

void on_glfw_error(int code, const char* text) {
    glfw_error_text = fmt::format("{} (0x{:x})", text ? text : "unknown", code);
}

[[noreturn]] void fail_no_display(const std::string& why) {
    fail(ErrorKind::internal, "no display for the viewer ({}); {}", why, offscreen_hint);
}

/// glfwInit / glfwTerminate.
struct GlfwSession {
    GlfwSession() {
        glfwSetErrorCallback(on_glfw_error);
        if (!glfwInit())
            fail_no_display("GLFW cannot start: " + glfw_error_text);
    }
    ~GlfwSession() { glfwTerminate(); }
    GlfwSession(const GlfwSession&) = delete;
    GlfwSession& operator=(const GlfwSession&) = delete;
};

/// The window and its OpenGL 3.3 core context, current on this thread.
struct Window {
    GLFWwindow* handle = nullptr;
    Window(int width, int height, bool resizable) {
        glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
        glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
        glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
        glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
        glfwWindowHint(GLFW_DEPTH_BITS, 24);
        glfwWindowHint(GLFW_SAMPLES, 0);  // multisampling is done in our own framebuffer
        glfwWindowHint(GLFW_RESIZABLE, resizable ? GLFW_TRUE : GLFW_FALSE);
        handle = glfwCreateWindow(width, height, "facetween view", nullptr, nullptr);
        if (!handle)
            fail_no_display("no window with an OpenGL 3.3 core context: " + glfw_error_text);
        glfwMakeContextCurrent(handle);
        glfwSwapInterval(0);
    }
    ~Window() { glfwDestroyWindow(handle); }
    Window(const Window&) = delete;
    Window& operator=(const Window&) = delete;
};

/// A multisampled colour + depth framebuffer of the window's size, resolved into the window's
/// back buffer (as the offscreen Renderer resolves into its read-back buffer).
class SceneTarget {
public:
    explicit SceneTarget(int samples) {
        GLint max_samples = 1;
        glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
        samples_ = std::clamp(samples, 1, std::max(1, int(max_samples)));
    }
    ~SceneTarget() { release(); }
    SceneTarget(const SceneTarget&) = delete;
    SceneTarget& operator=(const SceneTarget&) = delete;

    /// Binds the framebuffer to draw a width x height picture into.
    void bind(int width, int height) {
        if (samples_ > 1 && (width != width_ || height != height_)) {
            release();
            width_ = width;
            height_ = height;
            glGenFramebuffers(1, &framebuffer_);
            glGenRenderbuffers(1, &colour_);
            glGenRenderbuffers(1, &depth_);
            glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
            glBindRenderbuffer(GL_RENDERBUFFER, colour_);
            glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples_, GL_RGBA8, width, height);
            glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER,
                                      colour_);
            glBindRenderbuffer(GL_RENDERBUFFER, depth_);
            glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples_, GL_DEPTH_COMPONENT24, width,
                                             height);
            glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
            const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
            if (status != GL_FRAMEBUFFER_COMPLETE)
                fail(ErrorKind::internal, "the {} x {} viewer framebuffer is incomplete (0x{:04x})",
                     width, height, status);
        }
        glBindFramebuffer(GL_FRAMEBUFFER, samples_ > 1 ? framebuffer_ : 0);
        glViewport(0, 0, width, height);
    }

    /// Copies the picture into the window's back buffer and binds that.
    void resolve() {
        if (samples_ > 1) {
            glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_);
            glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
            glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT,
                              GL_NEAREST);
        }
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
    }

private:
    void release() {
        if (framebuffer_) {
            glDeleteFramebuffers(1, &framebuffer_);
            glDeleteRenderbuffers(1, &colour_);
            glDeleteRenderbuffers(1, &depth_);
        }
        framebuffer_ = colour_ = depth_ = 0;
        width_ = height_ = 0;
    }
    int samples_ = 1;
    int width_ = 0, height_ = 0;
    GLuint framebuffer_ = 0, colour_ = 0, depth_ = 0;
};

/// The window's back buffer, top row first, RGB.
Image read_back_buffer(int width, int height) {
    Image image(width, height, 3);
    std::vector<std::uint8_t> rows(image.pixels.size());
    glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
    glReadBuffer(GL_BACK);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, rows.data());
    for (int y = 0; y < height; ++y)
        std::copy_n(rows.data() + std::size_t(height - 1 - y) * image.row_stride(),
                    image.row_stride(), image.at(0, y));
    return image;
}

/// Small dots at uv points (image convention) into an RGB texture.
void paint_landmarks(const std::vector<Eigen::Vector2f>& a, const std::vector<Eigen::Vector2f>& b,
                     float t, Image& texture) {
    const int r = std::max(1, texture.width / 256);
    for (std::size_t i = 0; i < a.size(); ++i) {
        const Eigen::Vector2f uv = (1 - t) * a[i] + t * b[i];
        const int cx = int(uv.x() * float(texture.width)), cy = int(uv.y() * float(texture.height));
        for (int y = std::max(0, cy - r); y <= std::min(texture.height - 1, cy + r); ++y) {
            for (int x = std::max(0, cx - r); x <= std::min(texture.width - 1, cx + r); ++x) {
                std::uint8_t* p = texture.at(x, y);
                p[0] = 40;
                p[1] = 230;
                p[2] = 60;
            }
        }
    }
}

/// The user's camera on top of a preset View: zoom and pan in view space.
struct Camera {
    render::View view;
    float zoom = 1.0f;
    Eigen::Vector2f pan = Eigen::Vector2f::Zero();  ///< model units, view x right / y up
};

/// Where the playback is: `position` runs 0 -> 2 (there and back) when looping.
struct Playback {
    bool playing = false;
    bool loop = true;
    float speed = 1.0f;
    double position = 0;
    /// Advances by dt seconds; returns the raw (uneased) t in [0, 1].
    float advance(double dt, double seconds_per_way) {
        if (playing)
            position += dt * speed / seconds_per_way;
        if (loop) {
            position = std::fmod(position, 2.0);
        } else if (position >= 1.0) {
            position = 1.0;
            playing = false;
        }
        return float(position <= 1.0 ? position : 2.0 - position);
    }
};

double ms_since(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

}  // namespace

void ViewerOptions::validate() const {
    if (width < 64 || width > 8192 || height < 64 || height > 8192)
        fail(ErrorKind::usage, "--size {}x{}: expected 64..8192 each", width, height);
    if (!(t >= 0.0f && t <= 1.0f))
        fail(ErrorKind::usage, "--t {}: expected 0..1", t);
    if (!(benchmark_seconds >= 0 && benchmark_seconds <= 3600))
        fail(ErrorKind::usage, "--benchmark-seconds {}: expected 0..3600", benchmark_seconds);
    if (!(seconds_per_way > 0 && seconds_per_way <= 3600))
        fail(ErrorKind::usage, "--seconds {}: expected (0, 3600]", seconds_per_way);
    if (playback_samples < 1 || playback_samples > 16)
        fail(ErrorKind::usage, "--playback-samples {}: expected 1..16", playback_samples);
    if (playback_texture_size != 0 && (playback_texture_size < 16 || playback_texture_size > 8192))
        fail(ErrorKind::usage, "--playback-texture-size {}: expected 0 or 16..8192",
             playback_texture_size);
    render::RenderOptions r = shading;
    r.width = width;
    r.height = height;
    r.validate();
}

namespace {

/// The photo view in the window: the face at t in photo A (pipeline::InPhotoView, made
/// offscreen), uploaded to a texture and blitted into the window, fitted and centred. The
/// offscreen renderer's EGL context is only ever current on a thread of its own: Mesa refuses
/// to make it current (EGL_BAD_ACCESS) on the thread where the window's GLX context is.
class PhotoPanel {
public:
    PhotoPanel(const pipeline::PairResult& pair, const pipeline::FrameEngine& engine,
               const render::RenderOptions& shading, int height)
        : engine_(engine) {
        offscreen(
            [&] { view_.emplace(pair, engine, pipeline::InPhotoOptions{}, shading, height); });
        glGenTextures(1, &texture_);
        glGenFramebuffers(1, &framebuffer_);
    }
    ~PhotoPanel() {
        glDeleteFramebuffers(1, &framebuffer_);
        glDeleteTextures(1, &texture_);
        try {
            offscreen([&] { view_.reset(); });
        } catch (...) {
            // The renderer's objects go with its context.
        }
    }
    PhotoPanel(const PhotoPanel&) = delete;
    PhotoPanel& operator=(const PhotoPanel&) = delete;

    /// Draws the frame at t into the window's framebuffer (width x height) over `background`;
    /// returns the ms it took to make the frame (0 when t did not change).
    double draw(float t, int width, int height, const std::array<float, 4>& background) {
        double made_ms = 0;
        if (t != t_) {
            const Clock::time_point start = Clock::now();
            engine_.frame(t, frame_);
            offscreen([&] { view_->render(frame_, image_); });
            glBindTexture(GL_TEXTURE_2D, texture_);
            glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
            glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, image_.width, image_.height, 0, GL_RGB,
                         GL_UNSIGNED_BYTE, image_.pixels.data());
            glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
            glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
            glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_);
            glFramebufferTexture2D(GL_READ_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D,
                                   texture_, 0);
            t_ = t;
            made_ms = ms_since(start);
        }
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
        glViewport(0, 0, width, height);
        glClearColor(background[0], background[1], background[2], 1.0f);
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        const double scale = std::min(double(width) / image_.width, double(height) / image_.height);
        const int w = int(image_.width * scale), h = int(image_.height * scale);
        const int x0 = (width - w) / 2, y0 = (height - h) / 2;
        // Rows go up top first: the blit turns them over into GL's bottom-up window.
        glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_);
        glBlitFramebuffer(0, 0, image_.width, image_.height, x0, y0 + h, x0 + w, y0,
                          GL_COLOR_BUFFER_BIT, GL_LINEAR);
        glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
        return made_ms;
    }

private:
    /// Runs `work` on a thread of its own and waits for it (its exceptions come through).
    template <typename Work>
    static void offscreen(Work&& work) {
        std::async(std::launch::async, std::forward<Work>(work)).get();
    }

    const pipeline::FrameEngine& engine_;
    std::optional<pipeline::InPhotoView> view_;
    pipeline::Frame frame_;
    Image image_;
    float t_ = -1;
    GLuint texture_ = 0, framebuffer_ = 0;
};

/// The face as the viewer shows it: the engine's frame at t seen through the user's camera,
/// textured or grey, with or without the landmarks, drawn into the window's back buffer.
class FaceView {
public:
    /// `albedo`: the engine of the scene's albedos (relit and studio shading), or none.
    FaceView(const pipeline::FrameEngine& engine, const pipeline::FrameEngine* albedo,
             const ViewerOptions& options)
        : t(options.t),
          textured(options.textured),
          wireframe(options.wireframe),
          landmarks(options.landmarks),
          camera{options.view, 1.0f, Eigen::Vector2f::Zero()},
          shading(options.shading),
          engine_(engine),
          albedo_(albedo),
          // Still frames get the renderer's multisampling, frames while playing
          // playback_samples (as `morph` renders its animation frames: multisampling costs
          // several times a frame on llvmpipe).
          still_target_(options.shading.samples),
          playback_target_(options.playback_samples) {
        // The eyes and the mouth's interior (or the mouth cap), as in `morph`'s frames.
        drawer_.set_topology(engine.drawn_triangles(), engine.scene().uvs);
    }

    bool has_parts() const noexcept { return !engine_.scene().parts.empty(); }
    /// Draws the eyes and the mouth's interior, or the skin with the mouth cap alone.
    void show_parts(bool show) {
        drawer_.set_topology(io::drawn_triangles(engine_.scene(), show), engine_.scene().uvs);
    }
    bool parts = true;

    /// One frame at t; returns the interpolation ms (0 when nothing had to be interpolated).
    /// While playing, the texture morph runs at the engine's playback size: a frame that passes
    /// by in 1/30 s does not need the full texture, and the morph's cost goes with the texels.
    double draw(int width, int height) {
        if (in_photo && photo)
            return photo->draw(t, width, height, shading.background);
        const Clock::time_point start = Clock::now();
        const bool changed = update_mesh() | update_texture();
        const double interpolation_ms = changed ? ms_since(start) : 0.0;

        const render::Framing& framing = engine().framing();
        render::Framing zoomed = framing;
        zoomed.radius /= camera.zoom;
        Eigen::Matrix4f clip = render::clip_from_view(zoomed, width, height);
        // Zoom in x and y only: the depth range stays the face's.
        clip.row(2) = render::clip_from_view(framing, width, height).row(2);
        Eigen::Matrix4f pan = Eigen::Matrix4f::Identity();
        pan(0, 3) = camera.pan.x();
        pan(1, 3) = camera.pan.y();
        const Eigen::Matrix4f view = pan * render::view_from_model(camera.view, framing);

        SceneTarget& target = playing ? playback_target_ : still_target_;
        target.bind(width, height);
        const auto& bg = shading.background;
        glClearColor(bg[0], bg[1], bg[2], 1.0f);
        glClearDepth(1.0);
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        glPolygonMode(GL_FRONT_AND_BACK, wireframe ? GL_LINE : GL_FILL);
        const io::Scene& scene = engine().scene();
        const render::PhotoLights lights{scene.lights, scene.light_frames, t};
        drawer_.draw(frame_.vertices, frame_.normals, view, clip, shading, false,
                     shading.shading == render::Shading::relit ? &lights : nullptr);
        glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
        target.resolve();
        return interpolation_ms;
    }

    /// The framing's radius (model units), for panning.
    float radius() const noexcept { return engine_.framing().radius; }
    /// Whether relit and studio shading can be shown (the scene has albedos).
    bool has_albedo() const noexcept { return albedo_ != nullptr; }
    /// The shading, from the panel's choice; redoes the texture when the textures change.
    void set_shading(render::Shading mode) {
        if (mode != render::Shading::photo && !albedo_)
            return;
        texture_dirty |=
            (mode == render::Shading::photo) != (shading.shading == render::Shading::photo);
        shading.shading = mode;
    }
    /// The light of photo and studio shading, from angles in degrees (the panel's sliders and
    /// shift + drag): azimuth about the vertical, elevation above the horizontal.
    void set_light(float azimuth, float elevation) {
        light_azimuth = std::clamp(azimuth, -90.0f, 90.0f);
        light_elevation = std::clamp(elevation, -90.0f, 90.0f);
        const float az = light_azimuth * float(std::numbers::pi / 180),
                    el = light_elevation * float(std::numbers::pi / 180);
        shading.light_direction = {std::sin(az) * std::cos(el), std::sin(el),
                                   std::cos(az) * std::cos(el)};
    }
    float light_azimuth = 0, light_elevation = 0;

    /// The photo view, when the viewer has the photos (view A B), and whether it is shown.
    PhotoPanel* photo = nullptr;
    bool in_photo = false;

    float t;
    bool textured, wireframe, landmarks;
    bool playing = false;
    bool texture_dirty = true;  ///< redo the texture (a checkbox changed)
    Camera camera;
    render::RenderOptions shading;

private:
    const pipeline::FrameEngine& engine() const noexcept {
        return shading.shading != render::Shading::photo && albedo_ ? *albedo_ : engine_;
    }

    bool update_mesh() {
        if (t == mesh_t_)
            return false;
        engine_.mesh(t, frame_.vertices, frame_.normals);
        mesh_t_ = t;
        return true;
    }

    bool update_texture() {
        const bool dirty = texture_dirty;
        texture_dirty = false;
        const bool use_playback =
            playing && engine().texture_size(pipeline::TextureDetail::playback) !=
                           engine().texture_size(pipeline::TextureDetail::full);
        if (!textured) {
            if (dirty)
                drawer_.set_texture(untextured_, false);
            texture_t_ = -1;
            return false;
        }
        if (!dirty && t == texture_t_ && use_playback == texture_was_playback_)
            return false;
        Image& texture = use_playback ? playback_texture_ : frame_.texture;
        engine().texture(
            t, texture,
            use_playback ? pipeline::TextureDetail::playback : pipeline::TextureDetail::full);
        if (landmarks)
            paint_landmarks(engine().scene().uv_landmarks_a, engine().scene().uv_landmarks_b, t,
                            texture);
        drawer_.set_texture(texture, shading.mipmaps);
        texture_t_ = t;
        texture_was_playback_ = use_playback;
        return true;
    }

    const pipeline::FrameEngine& engine_;
    const pipeline::FrameEngine* albedo_;
    render::FaceDrawer drawer_;
    SceneTarget still_target_, playback_target_;
    const Image untextured_{1, 1, 3, 200};
    pipeline::Frame frame_;
    Image playback_texture_;
    float mesh_t_ = -1, texture_t_ = -1;
    bool texture_was_playback_ = false;
};

/// The keys and mouse of one frame: S (screenshot, returned), space, Esc, orbit, pan, zoom.
class InputHandler {
public:
    bool handle(GLFWwindow* window, FaceView& face, Playback& playback) {
        const ImGuiIO& io = ImGui::GetIO();
        const bool s_down = glfwGetKey(window, GLFW_KEY_S) == GLFW_PRESS;
        const bool space_down = glfwGetKey(window, GLFW_KEY_SPACE) == GLFW_PRESS;
        bool save_requested = false;
        if (!io.WantCaptureKeyboard) {
            save_requested = s_down && !s_was_down_;
            if (space_down && !space_was_down_)
                playback.playing = !playback.playing;
            if (glfwGetKey(window, GLFW_KEY_ESCAPE) == GLFW_PRESS)
                glfwSetWindowShouldClose(window, GLFW_TRUE);
        }
        s_was_down_ = s_down;
        space_was_down_ = space_down;
        if (io.WantCaptureMouse)
            return save_requested;
        Camera& camera = face.camera;
        if (io.MouseDown[0] && io.KeyShift) {  // shift + drag: the light
            face.set_light(face.light_azimuth + io.MouseDelta.x * 0.5f,
                           face.light_elevation - io.MouseDelta.y * 0.5f);
        } else if (io.MouseDown[0]) {  // orbit
            camera.view.yaw_deg =
                std::clamp(camera.view.yaw_deg - io.MouseDelta.x * 0.4, -180.0, 180.0);
            camera.view.pitch_deg =
                std::clamp(camera.view.pitch_deg + io.MouseDelta.y * 0.4, -89.0, 89.0);
        }
        if (io.MouseDown[1] || io.MouseDown[2]) {  // pan, in model units per pixel
            int w = 0, h = 0;
            glfwGetFramebufferSize(window, &w, &h);
            const float per_pixel =
                2.0f * radius_ / camera.zoom / float(std::max(1, std::min(w, h)));
            camera.pan += per_pixel * Eigen::Vector2f(io.MouseDelta.x, -io.MouseDelta.y);
        }
        if (io.MouseWheel != 0)
            camera.zoom = std::clamp(camera.zoom * std::pow(1.1f, io.MouseWheel), 0.2f, 20.0f);
        return save_requested;
    }
    explicit InputHandler(float radius) : radius_(radius) {}

private:
    float radius_;
    bool s_was_down_ = false, space_was_down_ = false;
};

/// The controls panel.
struct Controls {
    int easing = 0;

    void draw(FaceView& face, Playback& playback, double frame_ms, double interpolation_ms,
              const std::string& status) {
        ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
        ImGui::Begin("facetween", nullptr, ImGuiWindowFlags_AlwaysAutoResize);
        ImGui::Text("%.1f fps (%.1f ms), interpolation %.1f ms", 1000.0 / std::max(frame_ms, 1e-3),
                    frame_ms, interpolation_ms);
        if (ImGui::SliderFloat("t", &face.t, 0.0f, 1.0f, "%.3f"))
            playback.position = face.t;
        if (ImGui::Button(playback.playing ? "pause" : "play")) {
            playback.playing = !playback.playing;
            if (playback.playing && !playback.loop && playback.position >= 1.0)
                playback.position = 0;
        }
        ImGui::SameLine();
        ImGui::Checkbox("loop", &playback.loop);
        ImGui::SliderFloat("speed", &playback.speed, 0.1f, 4.0f, "%.2fx");
        ImGui::Combo("easing", &easing, "linear\0smoothstep\0ease-in-out\0");
        if (ImGui::Button("front"))
            face.camera = Camera{render::front_view, 1.0f, Eigen::Vector2f::Zero()};
        ImGui::SameLine();
        if (ImGui::Button("side"))
            face.camera = Camera{render::side_view, 1.0f, Eigen::Vector2f::Zero()};
        ImGui::SameLine();
        ImGui::Text("drag: orbit, right drag: pan, wheel: zoom");
        ImGui::Checkbox("wireframe", &face.wireframe);
        ImGui::SameLine();
        face.texture_dirty |= ImGui::Checkbox("landmarks", &face.landmarks);
        ImGui::SameLine();
        face.texture_dirty |= ImGui::Checkbox("texture", &face.textured);
        if (face.has_parts()) {
            ImGui::SameLine();
            if (ImGui::Checkbox("eyes and mouth", &face.parts))
                face.show_parts(face.parts);
        }
        if (face.photo) {
            ImGui::SameLine();
            ImGui::Checkbox("in the photo", &face.in_photo);
        }
        if (face.has_albedo()) {
            int mode = static_cast<int>(face.shading.shading);
            if (ImGui::Combo("shading", &mode, "photo\0relit\0studio\0"))
                face.set_shading(static_cast<render::Shading>(mode));
        }
        float azimuth = face.light_azimuth, elevation = face.light_elevation;
        bool light_changed = ImGui::SliderFloat("light azimuth", &azimuth, -90, 90, "%.0f deg");
        light_changed |= ImGui::SliderFloat("light elevation", &elevation, -90, 90, "%.0f deg");
        if (light_changed)
            face.set_light(azimuth, elevation);
        ImGui::Text("shift + drag: light (photo and studio shading; relit has the photos')");
        ImGui::Text("S: screenshot, space: play / pause, Esc: quit");
        if (!status.empty())
            ImGui::TextUnformatted(status.c_str());
        ImGui::End();
    }
};

/// Dear ImGui over the window, for the session's lifetime.
struct ImGuiSession {
    explicit ImGuiSession(GLFWwindow* window) {
        IMGUI_CHECKVERSION();
        ImGui::CreateContext();
        ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini in the user's folder
        ImGui::StyleColorsDark();
        ImGui_ImplGlfw_InitForOpenGL(window, true);
        ImGui_ImplOpenGL3_Init("#version 330 core");
    }
    ~ImGuiSession() {
        ImGui_ImplOpenGL3_Shutdown();
        ImGui_ImplGlfw_Shutdown();
        ImGui::DestroyContext();
    }
    ImGuiSession(const ImGuiSession&) = delete;
    ImGuiSession& operator=(const ImGuiSession&) = delete;
};

/// The interactive session: until the window closes or the benchmark time is over.
ViewerStats run_session(const Window& window, FaceView& face, const ViewerOptions& options) {
    const ImGuiSession imgui(window.handle);
    Playback playback;
    playback.playing = options.play || options.benchmark_seconds > 0;
    playback.loop = options.loop || options.benchmark_seconds > 0;
    playback.position = face.t;
    InputHandler input(face.radius());
    Controls controls;
    controls.easing = int(options.easing);
    const Clock::time_point session_start = Clock::now();
    Clock::time_point last = session_start;
    double interpolation_total = 0, frame_ms = 0, interpolation_ms = 0;
    int interpolated_frames = 0, shots = 0;
    std::string status;
    ViewerStats stats;
    while (!glfwWindowShouldClose(window.handle)) {
        glfwPollEvents();
        const Clock::time_point now = Clock::now();
        const double dt = std::chrono::duration<double>(now - last).count();
        last = now;
        frame_ms = 0.9 * frame_ms + 0.1 * dt * 1000.0;
        if (options.benchmark_seconds > 0 &&
            std::chrono::duration<double>(now - session_start).count() >= options.benchmark_seconds)
            break;
        const bool save_requested = input.handle(window.handle, face, playback);
        face.playing = playback.playing;
        if (playback.playing)
            face.t = animate::ease(animate::Easing(controls.easing),
                                   playback.advance(dt, options.seconds_per_way));

        int width = 0, height = 0;
        glfwGetFramebufferSize(window.handle, &width, &height);
        if (width <= 0 || height <= 0)
            continue;  // minimised
        if (const double ms = face.draw(width, height); ms > 0) {
            interpolation_ms = ms;
            interpolation_total += ms;
            ++interpolated_frames;
        }
        if (save_requested) {
            const std::filesystem::path path =
                options.screenshot_dir / fmt::format("facetween-{:04}.png", ++shots);
            try {
                io::save_image(path, read_back_buffer(width, height));
                status = "saved " + path.string();
            } catch (const Error& e) {
                status = e.what();
            }
        }
        ImGui_ImplOpenGL3_NewFrame();
        ImGui_ImplGlfw_NewFrame();
        ImGui::NewFrame();
        controls.draw(face, playback, frame_ms, interpolation_ms, status);
        ImGui::Render();
        ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
        glfwSwapBuffers(window.handle);
        ++stats.frames;
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - session_start).count();
    stats.fps = seconds > 0 ? stats.frames / seconds : 0;
    stats.interpolation_ms = interpolated_frames ? interpolation_total / interpolated_frames : 0;
    return stats;
}

}  // namespace

namespace {

ViewerStats run_viewer(const pipeline::FrameEngine& engine, const ViewerOptions& options,
                       const pipeline::FrameEngine* albedo, const pipeline::PairResult* pair) {
    options.validate();
    if (options.view.photo && !pair)
        fail(ErrorKind::usage,
             "--view photo: the photo view needs the photos (facetween view A B), a saved scene "
             "holds none");
    if (options.shading.shading != render::Shading::photo && !albedo)
        fail(ErrorKind::usage, "--shading {}: the scene has no albedo (made with --no-light)",
             render::shading_name(options.shading.shading));
    const char* display = std::getenv("DISPLAY");
    if (!display || !*display)
        fail_no_display("DISPLAY is not set");
    const bool screenshot_mode = !options.screenshot.empty();
    GlfwSession glfw;
    Window window(options.width, options.height, !screenshot_mode);
    FaceView face(engine, albedo, options);
    std::optional<PhotoPanel> photo;
    if (pair) {
        // The photo view at the window's height (at most the photo's), lit as the window is.
        const bool lit = options.shading.shading != render::Shading::photo && albedo;
        photo.emplace(*pair, lit ? *albedo : engine, options.shading,
                      std::min(options.height, pair->photos[0].photo.height));
        face.photo = &*photo;
        face.in_photo = options.view.photo;
    }
    if (!screenshot_mode)
        return run_session(window, face, options);
    int width = 0, height = 0;
    glfwGetFramebufferSize(window.handle, &width, &height);
    ViewerStats stats;
    stats.interpolation_ms = face.draw(width, height);
    glFinish();
    io::save_image(options.screenshot, read_back_buffer(width, height));
    glfwSwapBuffers(window.handle);
    stats.frames = 1;
    return stats;
}

}  // namespace

ViewerStats run_viewer(const pipeline::FrameEngine& engine, const ViewerOptions& options,
                       const pipeline::FrameEngine* albedo) {
    return run_viewer(engine, options, albedo, nullptr);
}

ViewerStats run_viewer(const pipeline::PairResult& pair, const ViewerOptions& options) {
    options.validate();
    std::optional<pipeline::FrameEngine> albedo;
    if (pair.scene.has_albedo())
        albedo.emplace(pair.scene, options.playback_texture_size, morph::TextureMorphOptions{},
                       render::Shading::relit);
    const pipeline::FrameEngine engine(pair.scene, options.playback_texture_size);
    return run_viewer(engine, options, albedo ? &*albedo : nullptr, &pair);
}

ViewerStats run_viewer(io::Scene scene, const ViewerOptions& options) {
    options.validate();
    // Everything that can refuse the scene comes before the window opens.
    std::optional<pipeline::FrameEngine> albedo;
    if (scene.has_albedo())
        albedo.emplace(scene, options.playback_texture_size, morph::TextureMorphOptions{},
                       render::Shading::relit);
    const pipeline::FrameEngine engine(std::move(scene), options.playback_texture_size);
    return run_viewer(engine, options, albedo ? &*albedo : nullptr);
}

}  // namespace facetween::viewer
