facetween_add_module(core
  SOURCES normals.cpp light.cpp mesh.cpp
  PUBLIC Eigen3::Eigen fmt::fmt)
