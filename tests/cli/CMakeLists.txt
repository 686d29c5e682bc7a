facetween_add_test(cli_test SOURCES cli_test.cpp LIBS facetween::io nlohmann_json::nlohmann_json)
add_dependencies(cli_test facetween_cli)
facetween_add_test(bench_cli_test SOURCES bench_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(bench_cli_test facetween_cli)
