facetween_add_test(facetween_texture_test
  SOURCES texture_test.cpp
  LIBS facetween::texture facetween::morph)
facetween_add_test(facetween_texture_photo_test
  SOURCES texture_photo_test.cpp
  LIBS facetween::texture facetween::morph facetween::fit facetween::model facetween::landmarks facetween::io
       facetween::export facetween::cv_private opencv_imgproc)
