facetween_add_test(io_obj_test SOURCES obj_test.cpp LIBS facetween::io)
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
facetween_add_test(io_test
  SOURCES codecs_test.cpp image_io_test.cpp pts_test.cpp files_test.cpp image_fixtures.cpp damaged_images.cpp
  LIBS facetween::io facetween::cv_private opencv_imgcodecs opencv_imgproc JPEG::JPEG GIF::GIF
       PNG::PNG nlohmann_json::nlohmann_json)
