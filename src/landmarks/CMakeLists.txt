# The compact predictor cache records its source's SHA-256 (OpenSSL's libcrypto, libssl-dev).
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
facetween_add_module(landmarks
  SOURCES detector.cpp compact_predictor.cpp
  PUBLIC facetween::core
  PRIVATE facetween::io dlib::dlib OpenSSL::Crypto opencv_imgproc Threads::Threads
  INTERNAL facetween::cv_private)
