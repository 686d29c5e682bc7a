# libFuzzer targets (FACETWEEN_BUILD_FUZZERS=ON; clang; scripts/fuzz.sh builds and runs them).
# The whole build is compiled with -fsanitize=fuzzer-no-link (top-level CMakeLists.txt), so the
# library code they reach is coverage-instrumented; sanitizers come from FACETWEEN_SANITIZE.
foreach(name image pts model model_text)
  add_executable(fuzz_${name} ${name}_fuzzer.cpp)
  target_link_libraries(fuzz_${name} PRIVATE facetween::io)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_model PRIVATE facetween::model)
target_link_libraries(fuzz_model_text PRIVATE facetween::model)
add_executable(fuzz_scene scene_fuzzer.cpp)
target_link_libraries(fuzz_scene PRIVATE facetween::io facetween::morph facetween::animate)
target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer)

# Seed corpora, generated (never copied): make_seeds OUT_DIR.
find_package(JPEG REQUIRED)
add_executable(fuzz_make_seeds make_seeds.cpp ${PROJECT_SOURCE_DIR}/tests/io/image_fixtures.cpp)
target_include_directories(fuzz_make_seeds PRIVATE ${PROJECT_SOURCE_DIR}/tests/io)
target_link_libraries(fuzz_make_seeds PRIVATE facetween::io opencv_core opencv_imgproc opencv_imgcodecs
                      JPEG::JPEG GIF::GIF)
