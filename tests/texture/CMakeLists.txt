facetween_add_test(facetween_texture_test
  SOURCES texture_test.cpp
  LIBS facetween::texture facetween::morph)
