#pragma once
// An OpenGL 3.3 core context through EGL with no window (internal to the render module).

#include <string>

namespace facetween::render::detail {

/// Owns one EGL context (and a tiny pbuffer where surfaceless contexts are not supported).
/// The displays themselves are initialised once per process and never terminated, so several
/// contexts can live side by side.
class EglContext {
public:
    /// Tries the platforms of FACETWEEN_EGL_PLATFORM (default: surfaceless, device, default)
    /// in order and leaves the first working context current. Throws Error(internal) naming
    /// every attempt and its failure when none works.
    EglContext();
    ~EglContext();
    EglContext(const EglContext&) = delete;
    EglContext& operator=(const EglContext&) = delete;

    /// Makes the context current on this thread (cheap when it already is).
    void make_current() const;
    const std::string& platform() const noexcept { return platform_; }

private:
    void* display_ = nullptr;
    void* context_ = nullptr;
    void* surface_ = nullptr;
    std::string platform_;
};

}  // namespace facetween::render::detail
