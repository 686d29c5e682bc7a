find_package(TinyGLTF REQUIRED)
facetween_add_test(export_test
  SOURCES export_test.cpp
  LIBS facetween::export facetween::io facetween::model GIF::GIF TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)
target_compile_definitions(export_test PRIVATE
    FACETWEEN_VALIDATOR="${PROJECT_SOURCE_DIR}/tools/gltf-validator/validate.js")
