#pragma once
// OpenGL 3.3 core declarations for the render module: the prototypes come from glcorearb.h and
// the entry points from libOpenGL (glvnd), which dispatches to the current context's driver.

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>

#include "facetween/core/error.hpp"

namespace facetween::render::detail {

/// Throws Error(internal) naming `what` when the GL has recorded an error.
inline void check_gl(const char* what) {
    const GLenum code = glGetError();
    if (code != GL_NO_ERROR)
        fail(ErrorKind::internal, "OpenGL error 0x{:04x} in {}", code, what);
}

}  // namespace facetween::render::detail
