facetween_add_test(landmarks_test SOURCES detector_test.cpp predictor_cache_test.cpp
  compact_predictor_test.cpp
  LIBS facetween::landmarks facetween::io dlib::dlib)
# The compact predictor's parser is private to the landmarks module.
target_include_directories(landmarks_test PRIVATE "${PROJECT_SOURCE_DIR}/src/landmarks")
