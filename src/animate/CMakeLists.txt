facetween_add_module(animate
  SOURCES easing.cpp interpolate.cpp
  PUBLIC facetween::core)
