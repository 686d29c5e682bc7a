facetween_add_module(animate
  SOURCES easing.cpp interpolate.cpp normals.cpp
  PUBLIC facetween::core)
