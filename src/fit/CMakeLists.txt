facetween_add_module(fit
  SOURCES fit.cpp overlay.cpp
  PUBLIC facetween::model facetween::core
  PRIVATE facetween::io opencv_imgproc)
