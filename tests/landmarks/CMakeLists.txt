facetween_add_test(landmarks_test SOURCES detector_test.cpp predictor_cache_test.cpp
  LIBS facetween::landmarks facetween::io dlib::dlib)
