facetween_add_module(fit
  SOURCES fit.cpp prepare.cpp fit_state.cpp contour.cpp solve.cpp refine.cpp projection.cpp
          landmark_projection.cpp
  PUBLIC facetween::model facetween::core
  PRIVATE opencv_core)
