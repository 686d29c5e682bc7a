pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# The image decoders: each format through its own library and that library's error callbacks.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(TIFF REQUIRED)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET libwebp)
facetween_add_module(io
  SOURCES files.cpp image_decoders.cpp image_io.cpp obj.cpp png_encoder.cpp pts.cpp scene.cpp
  PUBLIC facetween::core opencv_core
  PRIVATE opencv_imgproc opencv_imgcodecs PkgConfig::LIBDEFLATE
          JPEG::JPEG PNG::PNG TIFF::TIFF PkgConfig::WEBP GIF::GIF)
target_link_libraries(facetween_io PRIVATE nlohmann_json::nlohmann_json)  # the output folder marker, scene.json
