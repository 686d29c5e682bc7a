#include "egl_context.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <string_view>
#include <vector>

#include "facetween/core/error.hpp"
#include "gl.hpp"

namespace facetween::render::detail {
namespace {

const char* egl_error_name(EGLint code) {
    switch (code) {
        case EGL_SUCCESS:
            return "EGL_SUCCESS";
        case EGL_NOT_INITIALIZED:
            return "EGL_NOT_INITIALIZED";
        case EGL_BAD_ACCESS:
            return "EGL_BAD_ACCESS";
        case EGL_BAD_ALLOC:
            return "EGL_BAD_ALLOC";
        case EGL_BAD_ATTRIBUTE:
            return "EGL_BAD_ATTRIBUTE";
        case EGL_BAD_CONFIG:
            return "EGL_BAD_CONFIG";
        case EGL_BAD_CONTEXT:
            return "EGL_BAD_CONTEXT";
        case EGL_BAD_DISPLAY:
            return "EGL_BAD_DISPLAY";
        case EGL_BAD_MATCH:
            return "EGL_BAD_MATCH";
        case EGL_BAD_PARAMETER:
            return "EGL_BAD_PARAMETER";
        case EGL_BAD_SURFACE:
            return "EGL_BAD_SURFACE";
        default:
            return "EGL error";
    }
}

std::string last_error(std::string_view what) {
    return fmt::format("{} failed ({})", what, egl_error_name(eglGetError()));
}

bool has_extension(const char* extensions, std::string_view name) {
    if (!extensions)
        return false;
    std::string_view all(extensions);
    for (std::size_t start = 0; start < all.size();) {
        std::size_t end = all.find(' ', start);
        if (end == std::string_view::npos)
            end = all.size();
        if (all.substr(start, end - start) == name)
            return true;
        start = end + 1;
    }
    return false;
}

std::vector<std::string> requested_platforms() {
    const char* env = std::getenv("FACETWEEN_EGL_PLATFORM");
    if (!env || !*env)
        return {"surfaceless", "device", "default"};
    std::vector<std::string> platforms;
    std::string_view list(env);
    for (std::size_t start = 0; start <= list.size();) {
        std::size_t end = list.find(',', start);
        if (end == std::string_view::npos)
            end = list.size();
        const std::string_view name = list.substr(start, end - start);
        if (name == "surfaceless" || name == "device" || name == "default") {
            platforms.emplace_back(name);
        } else if (name != "none") {
            fail(ErrorKind::usage,
                 "FACETWEEN_EGL_PLATFORM='{}': '{}' is not one of surfaceless, device, default, "
                 "none",
                 env, name);
        }
        start = end + 1;
    }
    return platforms;
}

/// Candidate displays of one platform (a display may be returned more than once over calls:
/// EGL hands out the same handle for the same native display).
std::vector<EGLDisplay> displays_of(const std::string& platform, std::string& why) {
    const char* client_extensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    eglGetError();  // without EGL_EXT_client_extensions the query above fails harmlessly
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    std::vector<EGLDisplay> displays;
    if (platform == "default") {
        EGLDisplay display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
        if (display == EGL_NO_DISPLAY)
            why = last_error("eglGetDisplay(EGL_DEFAULT_DISPLAY)");
        else
            displays.push_back(display);
        return displays;
    }
    if (!get_platform_display) {
        why = "eglGetPlatformDisplayEXT is not available";
        return displays;
    }
    if (platform == "surfaceless") {
        if (!has_extension(client_extensions, "EGL_MESA_platform_surfaceless")) {
            why = "EGL_MESA_platform_surfaceless is not supported";
            return displays;
        }
        EGLDisplay display =
            get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
        if (display == EGL_NO_DISPLAY)
            why = last_error("eglGetPlatformDisplayEXT(surfaceless)");
        else
            displays.push_back(display);
        return displays;
    }
    // device
    auto query_devices =
        reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    if (!has_extension(client_extensions, "EGL_EXT_platform_device") || !query_devices) {
        why = "EGL_EXT_platform_device is not supported";
        return displays;
    }
    EGLDeviceEXT devices[16];
    EGLint device_count = 0;
    if (!query_devices(16, devices, &device_count) || device_count <= 0) {
        why = "eglQueryDevicesEXT found no EGL device";
        return displays;
    }
    for (EGLint i = 0; i < device_count; ++i) {
        EGLDisplay display = get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        if (display != EGL_NO_DISPLAY)
            displays.push_back(display);
    }
    if (displays.empty())
        why = last_error("eglGetPlatformDisplayEXT(device)");
    return displays;
}

/// The EGL displays this process initialised, and how many of its contexts live on each. A
/// display that served a renderer stays initialised until the process ends: terminating it would
/// pull the rug from under other contexts on it, re-initialising llvmpipe costs 40-60 ms, and
/// terminating the last one unloads the driver, which leaves its allocations behind. A display
/// that was only a rejected candidate (llvmpipe through the device platform after the surfaceless
/// one) is terminated as soon as nothing uses it, since every initialised Mesa display runs
/// threads of its own (llvmpipe's rasterisers, the shader cache queue) for the rest of the
/// process; it is remembered as software, so that later searches pass it over instead of
/// initialising it again each time (each round trip also leaves the driver's memory a few MiB
/// larger). Never destroyed, so a context destroyed during static destruction still finds it.
class Displays {
public:
    static Displays& instance() {
        static Displays& displays = *new Displays;
        return displays;
    }

    /// Initialises `display` unless it is already; counts one user of it.
    bool acquire(EGLDisplay display, std::string& why) {
        const std::lock_guard lock(mutex_);
        if (Entry* entry = find(display)) {
            ++entry->users;
            return true;
        }
        EGLint major = 0, minor = 0;
        if (!eglInitialize(display, &major, &minor)) {
            why = last_error("eglInitialize");
            return false;
        }
        entries_.push_back({display, 1, false});
        return true;
    }

    /// One user of `display` less; `served`: a renderer used it. A display left without users
    /// that never served is terminated.
    void release(EGLDisplay display, bool served) {
        const std::lock_guard lock(mutex_);
        Entry* entry = find(display);
        if (!entry)
            return;
        entry->served = entry->served || served;
        if (--entry->users == 0 && !entry->served) {
            eglTerminate(display);
            entries_.erase(entries_.begin() + (entry - entries_.data()));
        }
    }

    /// Marks `display` as one that renders in software (llvmpipe and the like).
    void mark_software(EGLDisplay display) {
        const std::lock_guard lock(mutex_);
        if (std::find(software_.begin(), software_.end(), display) == software_.end())
            software_.push_back(display);
    }

    bool known_software(EGLDisplay display) {
        const std::lock_guard lock(mutex_);
        return std::find(software_.begin(), software_.end(), display) != software_.end();
    }

private:
    struct Entry {
        EGLDisplay display;
        int users;
        bool served;
    };

    Entry* find(EGLDisplay display) {
        const auto it = std::find_if(entries_.begin(), entries_.end(),
                                     [&](const Entry& e) { return e.display == display; });
        return it == entries_.end() ? nullptr : &*it;
    }

    std::mutex mutex_;
    std::vector<Entry> entries_;
    std::vector<EGLDisplay> software_;
};

/// A context tried on one display: it holds one use of the display until adopted or discarded.
/// (EGL_NO_CONTEXT and EGL_NO_SURFACE are null: a failed creation leaves nothing to destroy.)
struct Candidate {
    EGLDisplay display = nullptr;
    EGLContext context = nullptr;
    EGLSurface surface = nullptr;
    bool software = false;
};

/// Destroys what the candidate holds and gives its use of the display back (nothing for none).
void discard(Candidate& candidate) {
    if (candidate.display == nullptr)
        return;
    if (candidate.surface != nullptr)
        eglDestroySurface(candidate.display, candidate.surface);
    if (candidate.context != nullptr)
        eglDestroyContext(candidate.display, candidate.context);
    Displays::instance().release(candidate.display, false);
    candidate = {};
}

/// An OpenGL 3.3 core context on `display`, made current once to ask what renders it and left
/// not current; none (and `why`) when the display cannot give one.
Candidate open_context(EGLDisplay display, std::string& why) {
    if (!Displays::instance().acquire(display, why))
        return {};
    Candidate candidate{display};
    if (!eglBindAPI(EGL_OPENGL_API)) {
        why = last_error("eglBindAPI(EGL_OPENGL_API)");
        discard(candidate);
        return {};
    }
    // Surface type 0: any config, since frames go to framebuffer objects, not surfaces.
    // clang-format off
    const EGLint config_attributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                                        EGL_SURFACE_TYPE, 0,
                                        EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8,
                                        EGL_NONE};
    // clang-format on
    EGLConfig config = nullptr;
    EGLint config_count = 0;
    if (!eglChooseConfig(display, config_attributes, &config, 1, &config_count) ||
        config_count < 1) {
        why = "no EGL config supports desktop OpenGL";
        discard(candidate);
        return {};
    }
    // clang-format off
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION, 3,
                                         EGL_CONTEXT_MINOR_VERSION, 3,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                         EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_NONE};
    // clang-format on
    candidate.context = eglCreateContext(display, config, EGL_NO_CONTEXT, context_attributes);
    if (candidate.context == EGL_NO_CONTEXT) {
        why = last_error("eglCreateContext(OpenGL 3.3 core)");
        discard(candidate);
        return {};
    }
    if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, candidate.context)) {
        // Without EGL_KHR_surfaceless_context a context needs some surface current.
        const EGLint pbuffer_attributes[] = {EGL_WIDTH, 16, EGL_HEIGHT, 16, EGL_NONE};
        candidate.surface = eglCreatePbufferSurface(display, config, pbuffer_attributes);
        if (candidate.surface == EGL_NO_SURFACE ||
            !eglMakeCurrent(display, candidate.surface, candidate.surface, candidate.context)) {
            why = last_error("eglMakeCurrent");
            discard(candidate);
            return {};
        }
    }
    const char* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const std::string_view name = renderer ? renderer : "";
    candidate.software = name.find("llvmpipe") != std::string_view::npos ||
                         name.find("softpipe") != std::string_view::npos ||
                         name.find("swrast") != std::string_view::npos;
    if (candidate.software)
        Displays::instance().mark_software(display);
    // Released again: every use goes through a Scope, on whichever thread.
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    return candidate;
}

}  // namespace

EglContext::EglContext() {
    std::vector<std::string> attempts;
    // With the default order, a software context is only the fallback to a hardware one.
    const char* env = std::getenv("FACETWEEN_EGL_PLATFORM");
    const bool search_hardware = !env || !*env;
    Candidate fallback;
    std::string fallback_platform;
    const auto adopt = [&](const Candidate& chosen, const std::string& platform) {
        display_ = chosen.display;
        context_ = chosen.context;
        surface_ = chosen.surface;
        platform_ = platform;
    };
    for (const std::string& platform : requested_platforms()) {
        std::string why;
        for (EGLDisplay display : displays_of(platform, why)) {
            // A software display would only be rejected again, with a fallback in hand.
            if (search_hardware && fallback.context != nullptr &&
                Displays::instance().known_software(display))
                continue;
            Candidate candidate = open_context(display, why);
            if (candidate.context == nullptr)
                continue;
            if (candidate.software && search_hardware) {
                // Mesa's surfaceless platform can land on llvmpipe on a machine whose GPU only
                // an EGL device (e.g. NVIDIA's driver) reaches: keep looking, keep the first.
                if (fallback.context == nullptr) {
                    fallback = candidate;
                    fallback_platform = platform;
                } else {
                    discard(candidate);
                }
                continue;
            }
            discard(fallback);
            adopt(candidate, platform);
            return;
        }
        attempts.push_back(fmt::format("{}: {}", platform, why.empty() ? "no display" : why));
    }
    if (fallback.context != nullptr) {
        adopt(fallback, fallback_platform);
        return;
    }
    std::string tried;
    for (const std::string& attempt : attempts)
        tried += (tried.empty() ? "" : "; ") + attempt;
    fail(ErrorKind::internal,
         "cannot create an OpenGL 3.3 context for rendering through EGL ({}); install Mesa's EGL "
         "and GL drivers (libegl-mesa0, libgl1-mesa-dri) or a GPU driver with EGL",
         tried.empty() ? "FACETWEEN_EGL_PLATFORM=none: no platform tried" : tried);
}

EglContext::~EglContext() {
    if (eglGetCurrentContext() == context_) {
        eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
    if (surface_)
        eglDestroySurface(display_, surface_);
    if (context_)
        eglDestroyContext(display_, context_);
    if (display_)
        Displays::instance().release(display_, true);
}

EglContext::Scope::Scope(const EglContext& context) {
    // The bound API is per thread, and eglGetCurrentContext answers for the bound one.
    if (eglQueryAPI() != EGL_OPENGL_API)
        eglBindAPI(EGL_OPENGL_API);
    context_ = eglGetCurrentContext();
    if (context_ == context.context_)
        return;
    display_ = eglGetCurrentDisplay();
    draw_ = eglGetCurrentSurface(EGL_DRAW);
    read_ = eglGetCurrentSurface(EGL_READ);
    EGLSurface surface = context.surface_ ? context.surface_ : EGL_NO_SURFACE;
    if (!eglMakeCurrent(context.display_, surface, surface, context.context_)) {
        const EGLint code = eglGetError();
        fail(ErrorKind::internal, "rendering: eglMakeCurrent failed ({}){}", egl_error_name(code),
             code == EGL_BAD_ACCESS ? ": the renderer is in use on another thread" : "");
    }
    switched_ = true;
}

EglContext::Scope::~Scope() {
    if (!switched_)
        return;
    if (context_ != EGL_NO_CONTEXT && display_ != EGL_NO_DISPLAY) {
        eglMakeCurrent(display_, draw_, read_, context_);
    } else {
        eglMakeCurrent(eglGetCurrentDisplay(), EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
}

}  // namespace facetween::render::detail
