facetween_add_test(pipeline_test SOURCES morph_job_test.cpp staged_test.cpp light_test.cpp
  face_parts_test.cpp in_photo_test.cpp
  LIBS facetween::pipeline facetween::io facetween::export facetween::cv_private opencv_imgproc
       nlohmann_json::nlohmann_json)
target_compile_definitions(pipeline_test PRIVATE
  FACETWEEN_VALIDATOR="${PROJECT_SOURCE_DIR}/tools/gltf-validator/validate.js")
set_tests_properties(${pipeline_test_TESTS} PROPERTIES TIMEOUT 600)
