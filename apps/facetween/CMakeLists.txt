# The facetween command line: main.cpp, the progress bar, and one cmd_<name>.cpp per subcommand
# (the table of subcommands is in commands.hpp).
file(GLOB _facetween_cli_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_executable(facetween_cli ${_facetween_cli_sources})
set_target_properties(facetween_cli PROPERTIES OUTPUT_NAME facetween
                      RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
target_link_libraries(facetween_cli PRIVATE facetween::facetween facetween_bench_harness CLI11::CLI11
                      nlohmann_json::nlohmann_json opencv_core)
facetween_warnings(facetween_cli)
# The `view` subcommand, when the viewer is built (FACETWEEN_BUILD_VIEWER; viewer/ is added first).
if(TARGET facetween_viewer)
  target_link_libraries(facetween_cli PRIVATE facetween_viewer)
  target_compile_definitions(facetween_cli PRIVATE FACETWEEN_HAS_VIEWER=1)
endif()
install(TARGETS facetween_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# `facetween bench` measures on the London pair 001 of the shared data folder by default.
target_compile_definitions(facetween_cli PRIVATE FACETWEEN_SHARED_DIR="${FACETWEEN_SHARED_DIR}")
