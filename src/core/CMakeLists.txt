facetween_add_module(core PUBLIC Eigen3::Eigen fmt::fmt)
