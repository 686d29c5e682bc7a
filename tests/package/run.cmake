# Installs the build into a temporary prefix, checks that no installed header includes OpenCV,
# then configures, builds and runs the consumer program against it with find_package(facetween).
set(prefix "${WORK_DIR}/prefix")
file(REMOVE_RECURSE "${WORK_DIR}")
execute_process(COMMAND "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}"
                RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "install failed: ${rc}")
endif()
# OpenCV stays inside the libraries (the adapter src/io/private is not installed).
file(GLOB_RECURSE headers "${prefix}/include/facetween/*")
foreach(header IN LISTS headers)
  file(STRINGS "${header}" opencv REGEX "#[ \t]*include[ \t]*[<\"]opencv")
  if(opencv)
    message(FATAL_ERROR "the installed header ${header} includes OpenCV: ${opencv}")
  endif()
endforeach()
if(NOT headers)
  message(FATAL_ERROR "no headers installed under ${prefix}/include/facetween")
endif()
execute_process(COMMAND "${CMAKE_COMMAND}" -S "${SOURCE_DIR}" -B "${WORK_DIR}/build" -G Ninja
                "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_BUILD_TYPE=Release
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring the consumer failed:\n${out}\n${err}")
endif()
execute_process(COMMAND "${CMAKE_COMMAND}" --build "${WORK_DIR}/build"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building the consumer failed:\n${out}\n${err}")
endif()
execute_process(COMMAND "${WORK_DIR}/build/consumer" RESULT_VARIABLE rc OUTPUT_VARIABLE out)
message(STATUS "${out}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the consumer failed: ${rc}")
endif()
file(REMOVE_RECURSE "${WORK_DIR}")
