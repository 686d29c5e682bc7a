add_executable(facetween_cli main.cpp progress.cpp cmd_landmarks.cpp)
set_target_properties(facetween_cli PROPERTIES OUTPUT_NAME facetween
                      RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
target_link_libraries(facetween_cli PRIVATE facetween::facetween CLI11::CLI11 nlohmann_json::nlohmann_json opencv_core)
facetween_warnings(facetween_cli)
install(TARGETS facetween_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
