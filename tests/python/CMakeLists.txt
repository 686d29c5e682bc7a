# The Python package's pytest suite (tests/python/test_*.py), one CTest test per file, and the
# examples (examples/python/*.py), each run as a test on the shared London pair. They import
# the build tree's package (PYTHONPATH=build/python); .ci/run also checks the one installed
# into .venv. Needs Debian's python3-pytest and python3-matplotlib.
if(NOT TARGET facetween_python)
  return()
endif()
set(_python_env
    "PYTHONPATH=${PROJECT_BINARY_DIR}/python"
    "FACETWEEN_CLI=$<TARGET_FILE:facetween_cli>"
    "FACETWEEN_SHARED_DEFAULT=${FACETWEEN_SHARED_DIR}"
    "MPLBACKEND=Agg"
    "PYTHONDONTWRITEBYTECODE=1")

file(GLOB _python_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.py")
foreach(test IN LISTS _python_tests)
  get_filename_component(name "${test}" NAME_WE)
  add_test(NAME python_${name}
           COMMAND "${Python3_EXECUTABLE}" -m pytest -q -p no:cacheprovider "${test}"
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
  set_tests_properties(python_${name} PROPERTIES ENVIRONMENT "${_python_env}" TIMEOUT 900
                       LABELS python)
endforeach()

set(_pair "${FACETWEEN_SHARED_DIR}/faces/pairs/london_001_neutral.jpg"
          "${FACETWEEN_SHARED_DIR}/faces/pairs/london_001_smile.jpg")
set(_example_out "${CMAKE_CURRENT_BINARY_DIR}/examples")
foreach(example inbetween_grid:png expression_over_t:png export_npz:npz)
  string(REPLACE ":" ";" parts "${example}")
  list(GET parts 0 name)
  list(GET parts 1 ext)
  add_test(NAME python_example_${name}
           COMMAND "${Python3_EXECUTABLE}" "${PROJECT_SOURCE_DIR}/examples/python/${name}.py"
                   ${_pair} -o "${_example_out}/${name}.${ext}")
  set_tests_properties(python_example_${name} PROPERTIES ENVIRONMENT "${_python_env}"
                       TIMEOUT 600 LABELS python SKIP_RETURN_CODE 77)
endforeach()
