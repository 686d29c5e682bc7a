facetween_add_test(facetween_texture_test
  SOURCES texture_test.cpp raster_test.cpp order_stats_test.cpp
  LIBS facetween::texture facetween::morph)
# raster_test.cpp and order_stats_test.cpp test the module's private rasteriser and order
# statistics (src/texture/raster_util.hpp, order_stats.hpp).
target_include_directories(facetween_texture_test PRIVATE "${PROJECT_SOURCE_DIR}/src/texture")
facetween_add_test(facetween_texture_photo_test
  SOURCES texture_photo_test.cpp
  LIBS facetween::texture facetween::morph facetween::fit facetween::model facetween::landmarks facetween::io
       facetween::export facetween::cv_private opencv_imgproc)
