facetween_add_module(landmarks
  SOURCES detector.cpp
  PUBLIC facetween::core
  PRIVATE facetween::io dlib::dlib opencv_imgproc Threads::Threads
  INTERNAL facetween::cv_private)
