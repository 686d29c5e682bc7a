facetween_add_test(cli_test SOURCES cli_test.cpp LIBS facetween::io nlohmann_json::nlohmann_json)
add_dependencies(cli_test facetween_cli)
