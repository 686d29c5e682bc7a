find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
facetween_add_module(render
  SOURCES egl_context.cpp face_drawer.cpp framing.cpp options.cpp renderer.cpp
  PUBLIC facetween::core
  PRIVATE OpenGL::OpenGL OpenGL::EGL opencv_core opencv_imgproc)
