facetween_add_test(facetween_morph_test
  SOURCES morph_test.cpp
  LIBS facetween::morph facetween::io facetween::landmarks facetween::export)
