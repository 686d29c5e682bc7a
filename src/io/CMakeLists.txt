pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
facetween_add_module(io
  SOURCES files.cpp image_io.cpp obj.cpp pts.cpp
  PUBLIC facetween::core opencv_core
  PRIVATE opencv_imgproc opencv_imgcodecs PkgConfig::STB)
