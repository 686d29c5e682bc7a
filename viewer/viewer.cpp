#include "facetween/viewer/viewer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <numbers>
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
#include <opencv2/imgproc.hpp>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/morph/texture_morph.hpp"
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

/// The texture downscaled to size x size (area averaging), for the playback texture morph.
Image downscaled(const Image& texture, int size) {
    cv::Mat small;
    cv::resize(io::mat_view(texture), small, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    return io::image_from_mat(small);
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

ViewerStats run_viewer(const pipeline::Scene& scene, const ViewerOptions& options) {
    options.validate();
    const char* display = std::getenv("DISPLAY");
    if (!display || !*display)
        fail_no_display("DISPLAY is not set");
    // Everything that can refuse the scene comes before the window opens.
    const morph::TextureMorph texture_morph(scene.texture_a, scene.texture_b, scene.uv_landmarks_a,
                                            scene.uv_landmarks_b);
    const animate::MeshMorph mesh_morph(scene.a, scene.b, scene.triangles);

    const bool screenshot_mode = !options.screenshot.empty();
    GlfwSession glfw;
    Window window(options.width, options.height, !screenshot_mode);

    render::FaceDrawer drawer;
    // The mouth cap closes the slit between the lips, as in `morph`'s frames.
    MatrixX3i drawn(scene.triangles.rows() + scene.mouth_cap.rows(), 3);
    drawn << scene.triangles, scene.mouth_cap;
    drawer.set_topology(drawn, scene.uvs);
    // Still frames get the renderer's multisampling, frames while playing playback_samples (as
    // `morph` renders its animation frames: multisampling costs several times a frame on
    // llvmpipe).
    SceneTarget still_target(options.shading.samples), playback_target(options.playback_samples);
    const Image untextured(1, 1, 3, 200);

    MatrixX3f vertices(mesh_morph.vertex_count(), 3), normals(mesh_morph.vertex_count(), 3);
    Image texture(scene.texture_a.width, scene.texture_a.height, 3);
    render::RenderOptions shading = options.shading;
    Camera camera{options.view, 1.0f, Eigen::Vector2f::Zero()};
    float t = options.t;
    bool textured = options.textured, wireframe = options.wireframe, landmarks = options.landmarks;
    float light_azimuth = 0, light_elevation = 0;
    int easing = int(options.easing);

    // One frame of the face at t, into the window's back buffer; returns the interpolation ms.
    // While playing, the texture morph runs at playback_texture_size (when smaller): a frame
    // that passes by in 1/30 s does not need the full texture, and the morph's cost goes with
    // the texel count.
    const int full_size = scene.texture_a.width;
    std::unique_ptr<morph::TextureMorph> playback_morph;
    Image playback_texture;
    if (options.playback_texture_size > 0 && options.playback_texture_size < full_size &&
        scene.texture_a.height == full_size) {
        const int size = options.playback_texture_size;
        playback_morph = std::make_unique<morph::TextureMorph>(
            downscaled(scene.texture_a, size), downscaled(scene.texture_b, size),
            scene.uv_landmarks_a, scene.uv_landmarks_b);
        playback_texture = Image(size, size, 3);
    }
    bool playing = false;
    float mesh_t = -1, texture_t = -1;
    bool texture_dirty = true, texture_was_playback = false;
    // One frame of the face at t, into the window's back buffer; returns the interpolation ms
    // (0 when nothing had to be interpolated).
    const auto draw_face = [&](int width, int height) {
        const Clock::time_point start = Clock::now();
        bool changed = false;
        if (t != mesh_t) {
            mesh_morph.evaluate(t, vertices, normals);
            mesh_t = t;
            changed = true;
        }
        const bool use_playback = playing && playback_morph;
        if (!textured) {
            if (texture_dirty)
                drawer.set_texture(untextured, false);
            texture_t = -1;
        } else if (texture_dirty || t != texture_t || use_playback != texture_was_playback) {
            const morph::TextureMorph& morph = use_playback ? *playback_morph : texture_morph;
            Image& target_texture = use_playback ? playback_texture : texture;
            morph.frame(t, target_texture);
            if (landmarks)
                paint_landmarks(scene.uv_landmarks_a, scene.uv_landmarks_b, t, target_texture);
            drawer.set_texture(target_texture, shading.mipmaps);
            texture_t = t;
            texture_was_playback = use_playback;
            changed = true;
        }
        texture_dirty = false;
        const double interpolation_ms = changed ? ms_since(start) : 0.0;

        render::Framing framing = scene.framing;
        const Eigen::Matrix4f depth = render::clip_from_view(framing, width, height);
        framing.radius /= camera.zoom;
        Eigen::Matrix4f clip = render::clip_from_view(framing, width, height);
        clip.row(2) = depth.row(2);  // zoom in x and y only: the depth range stays the face's
        Eigen::Matrix4f view = render::view_from_model(camera.view, scene.framing);
        Eigen::Matrix4f pan = Eigen::Matrix4f::Identity();
        pan(0, 3) = camera.pan.x();
        pan(1, 3) = camera.pan.y();
        view = pan * view;

        SceneTarget& target = playing ? playback_target : still_target;
        target.bind(width, height);
        const auto& bg = shading.background;
        glClearColor(bg[0], bg[1], bg[2], 1.0f);
        glClearDepth(1.0);
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        glPolygonMode(GL_FRONT_AND_BACK, wireframe ? GL_LINE : GL_FILL);
        drawer.draw(vertices, normals, view, clip, shading, false);
        glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
        target.resolve();
        return interpolation_ms;
    };

    ViewerStats stats;
    if (screenshot_mode) {
        int width = 0, height = 0;
        glfwGetFramebufferSize(window.handle, &width, &height);
        stats.interpolation_ms = draw_face(width, height);
        glFinish();
        io::save_image(options.screenshot, read_back_buffer(width, height));
        glfwSwapBuffers(window.handle);
        stats.frames = 1;
        return stats;
    }

    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini in the user's folder
    ImGui::StyleColorsDark();
    ImGui_ImplGlfw_InitForOpenGL(window.handle, true);
    ImGui_ImplOpenGL3_Init("#version 330 core");
    struct ImGuiSession {
        ~ImGuiSession() {
            ImGui_ImplOpenGL3_Shutdown();
            ImGui_ImplGlfw_Shutdown();
            ImGui::DestroyContext();
        }
    } imgui_session;

    Playback playback;
    playback.playing = options.play || options.benchmark_seconds > 0;
    playback.loop = options.loop || options.benchmark_seconds > 0;
    playback.position = t;
    const Clock::time_point session_start = Clock::now();
    Clock::time_point last = session_start;
    double interpolation_total = 0, frame_ms = 0, interpolation_ms = 0;
    int interpolated_frames = 0, shots = 0;
    bool s_was_down = false, space_was_down = false;
    std::string status;

    while (!glfwWindowShouldClose(window.handle)) {
        glfwPollEvents();
        const Clock::time_point now = Clock::now();
        const double dt = std::chrono::duration<double>(now - last).count();
        last = now;
        frame_ms = 0.9 * frame_ms + 0.1 * dt * 1000.0;
        if (options.benchmark_seconds > 0 &&
            std::chrono::duration<double>(now - session_start).count() >= options.benchmark_seconds)
            break;

        const ImGuiIO& io = ImGui::GetIO();
        const bool s_down = glfwGetKey(window.handle, GLFW_KEY_S) == GLFW_PRESS;
        const bool space_down = glfwGetKey(window.handle, GLFW_KEY_SPACE) == GLFW_PRESS;
        bool save_requested = false;
        if (!io.WantCaptureKeyboard) {
            save_requested = s_down && !s_was_down;
            if (space_down && !space_was_down)
                playback.playing = !playback.playing;
            if (glfwGetKey(window.handle, GLFW_KEY_ESCAPE) == GLFW_PRESS)
                glfwSetWindowShouldClose(window.handle, GLFW_TRUE);
        }
        s_was_down = s_down;
        space_was_down = space_down;
        if (!io.WantCaptureMouse) {
            if (io.MouseDown[0]) {  // orbit
                camera.view.yaw_deg =
                    std::clamp(camera.view.yaw_deg - io.MouseDelta.x * 0.4, -180.0, 180.0);
                camera.view.pitch_deg =
                    std::clamp(camera.view.pitch_deg + io.MouseDelta.y * 0.4, -89.0, 89.0);
            }
            if (io.MouseDown[1] || io.MouseDown[2]) {  // pan, in model units per pixel
                int w = 0, h = 0;
                glfwGetFramebufferSize(window.handle, &w, &h);
                const float per_pixel =
                    2.0f * scene.framing.radius / camera.zoom / float(std::max(1, std::min(w, h)));
                camera.pan += per_pixel * Eigen::Vector2f(io.MouseDelta.x, -io.MouseDelta.y);
            }
            if (io.MouseWheel != 0)
                camera.zoom = std::clamp(camera.zoom * std::pow(1.1f, io.MouseWheel), 0.2f, 20.0f);
        }

        playing = playback.playing;
        if (playback.playing)
            t = animate::ease(animate::Easing(easing),
                              playback.advance(dt, options.seconds_per_way));

        int width = 0, height = 0;
        glfwGetFramebufferSize(window.handle, &width, &height);
        if (width <= 0 || height <= 0)
            continue;  // minimised
        const double ms = draw_face(width, height);
        if (ms > 0) {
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
        ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
        ImGui::Begin("facetween", nullptr, ImGuiWindowFlags_AlwaysAutoResize);
        ImGui::Text("%.1f fps (%.1f ms), interpolation %.1f ms", 1000.0 / std::max(frame_ms, 1e-3),
                    frame_ms, interpolation_ms);
        if (ImGui::SliderFloat("t", &t, 0.0f, 1.0f, "%.3f"))
            playback.position = t;
        if (ImGui::Button(playback.playing ? "pause" : "play")) {
            playback.playing = !playback.playing;
            if (playback.playing && !playback.loop && playback.position >= 1.0)
                playback.position = 0;
        }
        ImGui::SameLine();
        ImGui::Checkbox("loop", &playback.loop);
        ImGui::SliderFloat("speed", &playback.speed, 0.1f, 4.0f, "%.2fx");
        ImGui::Combo("easing", &easing, "linear\0smoothstep\0ease-in-out\0");
        if (ImGui::Button("front")) {
            camera = Camera{render::front_view, 1.0f, Eigen::Vector2f::Zero()};
        }
        ImGui::SameLine();
        if (ImGui::Button("side")) {
            camera = Camera{render::side_view, 1.0f, Eigen::Vector2f::Zero()};
        }
        ImGui::SameLine();
        ImGui::Text("drag: orbit, right drag: pan, wheel: zoom");
        ImGui::Checkbox("wireframe", &wireframe);
        ImGui::SameLine();
        texture_dirty |= ImGui::Checkbox("landmarks", &landmarks);
        ImGui::SameLine();
        texture_dirty |= ImGui::Checkbox("texture", &textured);
        bool light_changed =
            ImGui::SliderFloat("light azimuth", &light_azimuth, -90, 90, "%.0f deg");
        light_changed |=
            ImGui::SliderFloat("light elevation", &light_elevation, -90, 90, "%.0f deg");
        if (light_changed) {
            const float az = light_azimuth * float(std::numbers::pi / 180),
                        el = light_elevation * float(std::numbers::pi / 180);
            shading.light_direction = {std::sin(az) * std::cos(el), std::sin(el),
                                       std::cos(az) * std::cos(el)};
        }
        ImGui::Text("S: screenshot, space: play / pause, Esc: quit");
        if (!status.empty())
            ImGui::TextUnformatted(status.c_str());
        ImGui::End();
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

}  // namespace facetween::viewer
