# Test support: locating the shared test data (photos and model files).
add_library(facetween_test_support STATIC common/test_support.cpp)
target_include_directories(facetween_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(facetween_test_support PUBLIC GTest::gtest facetween::core)
target_compile_definitions(facetween_test_support PRIVATE
    FACETWEEN_SHARED_DIR="${FACETWEEN_SHARED_DIR}"
    FACETWEEN_CLI_PATH="$<TARGET_FILE:facetween_cli>")

foreach(module core io landmarks model fit texture morph animate render export pipeline batch cli package viewer python)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()
