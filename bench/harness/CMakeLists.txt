#The measuring code shared by `facetween bench` and the Google Benchmark programs in bench /:
#built always(the CLI needs it), never installed.
add_library(facetween_bench_harness STATIC bench_harness.cpp)
    target_include_directories(facetween_bench_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
        target_link_libraries(facetween_bench_harness PUBLIC facetween::facetween)
            facetween_warnings(facetween_bench_harness)
