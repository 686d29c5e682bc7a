facetween_add_module(fit
  SOURCES fit.cpp landmark_projection.cpp overlay.cpp
  PUBLIC facetween::model facetween::core
  PRIVATE facetween::io opencv_imgproc)
