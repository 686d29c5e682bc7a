# Google Benchmark programs: every bench/<name>_bench.cpp becomes the program facetween_<name>_bench
# (figures and the commands that produce them: docs/BENCHMARKS.md).
file(GLOB _facetween_benches CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp")
foreach(source IN LISTS _facetween_benches)
  get_filename_component(name ${source} NAME_WE)
  add_executable(facetween_${name} ${source})
  target_link_libraries(facetween_${name} PRIVATE facetween::facetween benchmark::benchmark)
  target_compile_definitions(facetween_${name} PRIVATE FACETWEEN_SHARED_DIR="${FACETWEEN_SHARED_DIR}")
  set_target_properties(facetween_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bench")
  facetween_warnings(facetween_${name})
endforeach()
