facetween_add_test(facetween_fit_test SOURCES fit_test.cpp perspective_test.cpp synthetic.cpp
  LIBS facetween::fit facetween::landmarks facetween::io facetween::export)
facetween_add_test(facetween_fit_cli_test SOURCES fit_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
