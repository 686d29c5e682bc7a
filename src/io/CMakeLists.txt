pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# The image decoders: each format through its own library and that library's error callbacks.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(TIFF REQUIRED)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET libwebp)

# The OpenCV adapter (private/facetween/io/cv_image.hpp: cv::Mat views of Image) for the sources
# that use OpenCV inside: build tree only, never installed or exported. A module lists it under
# INTERNAL (facetween_add_module), a program or test links it as usual.
add_library(facetween_cv_private INTERFACE)
add_library(facetween::cv_private ALIAS facetween_cv_private)
target_include_directories(facetween_cv_private INTERFACE
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/private>)
target_link_libraries(facetween_cv_private INTERFACE facetween::core opencv_core)

facetween_add_module(io
  SOURCES bmp_decoder.cpp files.cpp image_decoders.cpp image_io.cpp jpeg_encoder.cpp obj.cpp
          png_encoder.cpp pts.cpp scene.cpp
  PUBLIC facetween::core
  PRIVATE opencv_core opencv_imgproc PkgConfig::LIBDEFLATE
          JPEG::JPEG PNG::PNG TIFF::TIFF PkgConfig::WEBP GIF::GIF
  INTERNAL facetween::cv_private)
target_link_libraries(facetween_io PRIVATE nlohmann_json::nlohmann_json)  # the output folder marker, scene.json
