pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)
find_package(TinyGLTF REQUIRED)
facetween_add_module(export
  SOURCES frame_writer.cpp gif.cpp gif_lzw.cpp gif_palette.cpp gltf.cpp mesh_checks.cpp
          mesh_sequence.cpp mp4.cpp overlay.cpp png.cpp sheet.cpp
  PUBLIC facetween::fit facetween::core
  PRIVATE facetween::io opencv_imgproc PkgConfig::LIBAV TinyGLTF::TinyGLTF Threads::Threads
  INTERNAL facetween::cv_private)
