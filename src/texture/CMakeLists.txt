find_package(OpenCV 4 REQUIRED COMPONENTS photo)
facetween_add_module(texture
  SOURCES uv_raster.cpp extract.cpp fuse.cpp light.cpp quality.cpp skin_detail.cpp
  PUBLIC facetween::core
  PRIVATE facetween::io opencv_core opencv_imgproc opencv_photo
  INTERNAL facetween::cv_private)
