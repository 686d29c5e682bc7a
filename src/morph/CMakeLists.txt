facetween_add_module(morph
  SOURCES delaunay.cpp warp.cpp texture_morph.cpp photo_morph.cpp in_photo.cpp
  PUBLIC facetween::core
  PRIVATE facetween::io opencv_core opencv_imgproc
  INTERNAL facetween::cv_private)
