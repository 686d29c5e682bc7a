cmake_minimum_required(VERSION 3.25)
project(facetween VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Two photos of one person -> a textured 3D face morph")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FACETWEEN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FACETWEEN_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(FACETWEEN_BUILD_VIEWER "Build the interactive viewer (GLFW + Dear ImGui)" ON)
set(FACETWEEN_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")
set(FACETWEEN_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH
    "Folder holding the test photos (faces/) and model files (models/sfm/) used by the tests")

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(FacetweenModule)
include(GNUInstallDirs)

# No code here reads errno after a math call: without this flag every sqrt carries a branch to
# the library's (for errno on a negative argument), and no loop of square roots vectorises (the
# light stage's albedo pass, 12 % faster; results are bit for bit the same).
add_compile_options(-fno-math-errno)

if(FACETWEEN_SANITIZE)
  add_compile_options(-fsanitize=${FACETWEEN_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${FACETWEEN_SANITIZE})
endif()
option(FACETWEEN_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; see scripts/fuzz.sh)" OFF)
if(FACETWEEN_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FACETWEEN_BUILD_FUZZERS needs clang (CXX=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Project version and git revision, for --version and report.json.
execute_process(COMMAND git rev-parse --short=12 HEAD
                WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}"
                OUTPUT_VARIABLE FACETWEEN_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET RESULT_VARIABLE _git_rc)
if(NOT _git_rc EQUAL 0 OR NOT FACETWEEN_GIT_REVISION)
  set(FACETWEEN_GIT_REVISION "unknown")
endif()
configure_file(cmake/version.hpp.in "${PROJECT_BINARY_DIR}/include/facetween/core/version.hpp" @ONLY)

# Dependencies: all from Debian 12 packages (scripts/setup.sh installs them).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(dlib REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(toml11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GIFLIB IMPORTED_TARGET QUIET libgif)
find_package(GIF REQUIRED)
find_package(Threads REQUIRED)

# The Python package (python/): on by default where Python 3 with its headers, numpy and
# pybind11 are found (Debian: python3-dev python3-numpy pybind11-dev), off in sanitizer builds
# (an instrumented extension needs the sanitizer runtime preloaded into python3).
# -DPython3_EXECUTABLE picks the interpreter (scripts/setup.sh: Debian's /usr/bin/python3).
find_package(Python3 3.9 QUIET COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG QUIET)
set(_facetween_python_default OFF)
if(Python3_FOUND AND pybind11_FOUND AND NOT FACETWEEN_SANITIZE)
  execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import numpy"
                  RESULT_VARIABLE _numpy_rc OUTPUT_QUIET ERROR_QUIET)
  if(_numpy_rc EQUAL 0)
    set(_facetween_python_default ON)
  endif()
endif()
option(FACETWEEN_BUILD_PYTHON "Build the Python module facetween (python/)"
       ${_facetween_python_default})

add_subdirectory(src)
add_subdirectory(bench/harness)
# The viewer before the CLI, which gets the `view` subcommand when the viewer target exists.
if(FACETWEEN_BUILD_VIEWER AND EXISTS "${PROJECT_SOURCE_DIR}/viewer/CMakeLists.txt")
  add_subdirectory(viewer)
endif()
add_subdirectory(apps/facetween)

if(FACETWEEN_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(FACETWEEN_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(FACETWEEN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(FACETWEEN_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# Exported CMake package: find_package(facetween) -> facetween::facetween.
include(CMakePackageConfigHelpers)
install(DIRECTORY include/facetween DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES "${PROJECT_BINARY_DIR}/include/facetween/core/version.hpp"
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/facetween/core)
install(EXPORT facetweenTargets NAMESPACE facetween::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/facetween)
configure_package_config_file(cmake/facetweenConfig.cmake.in
        "${PROJECT_BINARY_DIR}/facetweenConfig.cmake"
        INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/facetween)
write_basic_package_version_file("${PROJECT_BINARY_DIR}/facetweenConfigVersion.cmake"
        COMPATIBILITY SameMinorVersion)
install(FILES "${PROJECT_BINARY_DIR}/facetweenConfig.cmake"
        "${PROJECT_BINARY_DIR}/facetweenConfigVersion.cmake"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/facetween)
