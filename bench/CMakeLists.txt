# Google Benchmark programs: every bench/<name>_bench.cpp becomes the program facetween_<name>_bench
# (figures and the commands that produce them: docs/BENCHMARKS.md). They may use OpenCV and its
# adapter (facetween::cv_private) to build their inputs.
file(GLOB _facetween_benches CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp")
foreach(source IN LISTS _facetween_benches)
  get_filename_component(name ${source} NAME_WE)
  add_executable(facetween_${name} ${source})
  target_link_libraries(facetween_${name} PRIVATE facetween_bench_harness facetween::cv_private
                        benchmark::benchmark)
  target_compile_definitions(facetween_${name} PRIVATE FACETWEEN_SHARED_DIR="${FACETWEEN_SHARED_DIR}")
  set_target_properties(facetween_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bench")
  facetween_warnings(facetween_${name})
endforeach()

# Not a benchmark: many morphs in one process, the resident set after each (docs/HARDENING.md).
add_executable(facetween_morph_soak morph_soak.cpp)
target_link_libraries(facetween_morph_soak PRIVATE facetween::facetween)
target_compile_definitions(facetween_morph_soak PRIVATE FACETWEEN_SHARED_DIR="${FACETWEEN_SHARED_DIR}")
set_target_properties(facetween_morph_soak PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bench")
facetween_warnings(facetween_morph_soak)
if(FACETWEEN_BUILD_TESTS)
  # The short version: 5 small morphs; after the first, the heap in use may not grow by more than
  # 2 MiB (a texture of 512 x 512 lost per run is 0.75 MiB), and after the second (run 2 fills
  # the allocator's arenas: 12-17 MiB) the resident set by more than 16 MiB (runs 3-5 added
  # -6 to +10 MiB here; the 50-run figures are in docs/HARDENING.md).
  add_test(NAME morph_soak_short
           COMMAND facetween_morph_soak --runs 5 --settle-runs 2 --max-growth-mib 16
                   --max-heap-growth-mib 2)
endif()

# The GIF bench runs the encoder before issue 21 beside the new one: that baseline copy
# (gif_reference.cpp) is built into this program only.
target_sources(facetween_gif_bench PRIVATE gif_reference.cpp)
target_link_libraries(facetween_gif_bench PRIVATE GIF::GIF)
