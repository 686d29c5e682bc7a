pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
facetween_add_module(io
  SOURCES files.cpp image_io.cpp obj.cpp png_encoder.cpp pts.cpp
  PUBLIC facetween::core opencv_core
  PRIVATE opencv_imgproc opencv_imgcodecs PkgConfig::STB PkgConfig::LIBDEFLATE)
