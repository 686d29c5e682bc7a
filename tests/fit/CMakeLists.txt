facetween_add_test(facetween_fit_test SOURCES fit_test.cpp
  LIBS facetween::fit facetween::landmarks facetween::io)
