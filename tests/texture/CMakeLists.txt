facetween_add_test(facetween_texture_test
  SOURCES texture_test.cpp raster_test.cpp
  LIBS facetween::texture facetween::morph)
# raster_test.cpp tests the module's private rasteriser (src/texture/raster_util.hpp).
target_include_directories(facetween_texture_test PRIVATE "${PROJECT_SOURCE_DIR}/src/texture")
facetween_add_test(facetween_texture_photo_test
  SOURCES texture_photo_test.cpp
  LIBS facetween::texture facetween::morph facetween::fit facetween::model facetween::landmarks facetween::io
       facetween::export facetween::cv_private opencv_imgproc)
