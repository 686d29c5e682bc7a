facetween_add_test(facetween_morph_test
  SOURCES morph_test.cpp in_photo_test.cpp
  LIBS facetween::morph facetween::io facetween::landmarks facetween::export)
