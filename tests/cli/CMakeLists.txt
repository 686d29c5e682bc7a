facetween_add_test(cli_test SOURCES cli_test.cpp LIBS facetween::io nlohmann_json::nlohmann_json)
add_dependencies(cli_test facetween_cli)
facetween_add_test(bench_cli_test SOURCES bench_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(bench_cli_test facetween_cli)
# Runs of `facetween morph` stopped by SIGINT / SIGTERM, and two at once.
facetween_add_test(signal_cli_test SOURCES signal_cli_test.cpp
  LIBS facetween::io nlohmann_json::nlohmann_json)
add_dependencies(signal_cli_test facetween_cli)
# `facetween morph` error paths.
facetween_add_test(morph_cli_test SOURCES morph_cli_test.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(morph_cli_test facetween_cli)
# Damaged photos through the command line: exit codes, one error or warning line, no library output.
find_package(JPEG REQUIRED)
facetween_add_test(decoder_cli_test
  SOURCES decoder_cli_test.cpp ../io/image_fixtures.cpp ../io/damaged_images.cpp
  LIBS nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc JPEG::JPEG GIF::GIF)
target_include_directories(decoder_cli_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/io)
add_dependencies(decoder_cli_test facetween_cli)
# A corrupt model folder (checksum mismatch, impossible values, malformed SHA256SUMS): exit 5.
facetween_add_test(model_cli_test SOURCES model_cli_test.cpp)
add_dependencies(model_cli_test facetween_cli)
# Output folders and files: what --force may replace, claims, leftovers.
facetween_add_test(output_cli_test SOURCES output_cli_test.cpp LIBS facetween::io)
add_dependencies(output_cli_test facetween_cli)
