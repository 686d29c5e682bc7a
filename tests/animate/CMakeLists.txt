facetween_add_test(animate_test
  SOURCES easing_test.cpp interpolate_test.cpp
  LIBS facetween::animate)
