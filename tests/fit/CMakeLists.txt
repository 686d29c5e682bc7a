facetween_add_test(facetween_fit_test
  SOURCES fit_test.cpp perspective_test.cpp projection_test.cpp synthetic.cpp
  LIBS facetween::fit facetween::landmarks facetween::io facetween::export)
# projection_test.cpp tests the fit's private camera class (src/fit/projection.hpp).
target_include_directories(facetween_fit_test PRIVATE "${PROJECT_SOURCE_DIR}/src/fit")
facetween_add_test(facetween_fit_cli_test SOURCES fit_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
