# facetween_add_module(NAME SOURCES ... [PUBLIC ...] [PRIVATE ...] [INTERNAL ...])
# One static library per pipeline module: target facetween_<NAME>, alias facetween::<NAME>,
# exported. PUBLIC / PRIVATE list link dependencies (other modules as facetween::<name>).
# INTERNAL lists targets of the build tree only, used privately (facetween::cv_private): they are
# linked as $<BUILD_INTERFACE:...>, so the exported package does not name them; the libraries
# they bring (OpenCV) must be in PRIVATE too, for the installed static libraries.

function(facetween_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
endfunction()

function(facetween_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE;INTERNAL" ${ARGN})
  set(target facetween_${name})
  if(ARG_SOURCES)
    add_library(${target} STATIC ${ARG_SOURCES})
    set(scope PUBLIC)
    set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    target_link_libraries(${target} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
    foreach(internal IN LISTS ARG_INTERNAL)
      target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:${internal}>)
    endforeach()
    facetween_warnings(${target})
  else()
    add_library(${target} INTERFACE)  # header-only module
    set(scope INTERFACE)
    target_link_libraries(${target} INTERFACE ${ARG_PUBLIC})
  endif()
  add_library(facetween::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(${target} ${scope}
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
      $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(${target} ${scope} cxx_std_20)
  install(TARGETS ${target} EXPORT facetweenTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  set_property(GLOBAL APPEND PROPERTY FACETWEEN_MODULES ${target})
endfunction()

# facetween_add_test(NAME SOURCES ... LIBS ...): a GoogleTest program registered with CTest.
function(facetween_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} facetween_test_support GTest::gtest_main)
  facetween_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "FACETWEEN_CLI=$<TARGET_FILE:facetween_cli>")
endfunction()
