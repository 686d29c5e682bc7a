# The Python package facetween: the native module facetween._facetween (pybind11, numpy) over
# the library, and the package around it (python/facetween/). ${PROJECT_BINARY_DIR}/python is an
# importable folder (PYTHONPATH=build/python) with the module and the package's files; pip
# (pyproject.toml, setup.py) builds the target facetween_python and installs that folder.
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG REQUIRED)
execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import numpy"
                RESULT_VARIABLE _numpy_rc OUTPUT_QUIET ERROR_QUIET)
if(NOT _numpy_rc EQUAL 0)
  message(FATAL_ERROR "FACETWEEN_BUILD_PYTHON: ${Python3_EXECUTABLE} cannot import numpy "
                      "(Debian: python3-numpy; -DPython3_EXECUTABLE picks another interpreter)")
endif()

set(FACETWEEN_PYTHON_PACKAGE_DIR "${PROJECT_BINARY_DIR}/python/facetween" CACHE INTERNAL "")
pybind11_add_module(facetween_python MODULE NO_EXTRAS
    src/arrays.cpp src/call.cpp src/errors.cpp src/model.cpp src/module.cpp src/options.cpp
    src/pair.cpp src/pipeline.cpp)
set_target_properties(facetween_python PROPERTIES OUTPUT_NAME _facetween
                      LIBRARY_OUTPUT_DIRECTORY "${FACETWEEN_PYTHON_PACKAGE_DIR}")
target_link_libraries(facetween_python PRIVATE facetween::facetween)
# The static libraries' symbols stay inside the module (no clash with other extensions).
target_link_options(facetween_python PRIVATE -Wl,--exclude-libs,ALL)
facetween_warnings(facetween_python)

foreach(file __init__.py __init__.pyi py.typed)
  configure_file(facetween/${file} "${FACETWEEN_PYTHON_PACKAGE_DIR}/${file}" COPYONLY)
endforeach()
