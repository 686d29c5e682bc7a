facetween_add_module(core
  SOURCES normals.cpp light.cpp
  PUBLIC Eigen3::Eigen fmt::fmt)
