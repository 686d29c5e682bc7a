#pragma once
// An OpenGL 3.3 core context through EGL with no window (internal to the render module).

#include <string>

namespace facetween::render::detail {

/// Owns one EGL context (and a tiny pbuffer where surfaceless contexts are not supported).
/// Several contexts can live side by side: a display that served a context stays initialised
/// until the process exits; one that was only tried and rejected is terminated again
/// (egl_context.cpp, Displays).
class EglContext {
public:
    /// Tries the platforms of FACETWEEN_EGL_PLATFORM (default: surfaceless, device, default)
    /// in order and keeps the first context that can be made current (left not current); with the
    /// default order a hardware context wins over an earlier software (llvmpipe) one. Throws
    /// Error(internal) naming every attempt and its failure when none works.
    EglContext();
    ~EglContext();
    EglContext(const EglContext&) = delete;
    EglContext& operator=(const EglContext&) = delete;

    /// Makes the context current on this thread for the life of the object, then restores the
    /// context that was current before (none, or e.g. a window's), so a renderer is not tied
    /// to the thread that made it. Throws Error(internal) when the context cannot be made
    /// current (for instance while another thread is inside a call on it).
    class Scope {
    public:
        explicit Scope(const EglContext& context);
        ~Scope();
        Scope(const Scope&) = delete;
        Scope& operator=(const Scope&) = delete;

    private:
        void* display_ = nullptr;
        void* draw_ = nullptr;
        void* read_ = nullptr;
        void* context_ = nullptr;
        bool switched_ = false;
    };

    const std::string& platform() const noexcept { return platform_; }

private:
    void* display_ = nullptr;
    void* context_ = nullptr;
    void* surface_ = nullptr;
    std::string platform_;
};

}  // namespace facetween::render::detail
