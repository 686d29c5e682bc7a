facetween_add_test(batch_test SOURCES batch_test.cpp
  LIBS facetween::pipeline facetween::io nlohmann_json::nlohmann_json)
set_tests_properties(${batch_test_TESTS} PROPERTIES TIMEOUT 600)

# The batch as a job array on a real single-node Slurm cluster (scripts/slurm_local.sh starts
# it; root only). Exit 77 (skipped) when no cluster can start, except under CI=true, where that
# is a failure.
add_test(NAME BatchSlurm.ArrayMergeCancelAndResubmit
  COMMAND bash "${PROJECT_SOURCE_DIR}/tests/batch/slurm_test.sh" "${PROJECT_BINARY_DIR}"
          "${FACETWEEN_SHARED_DIR}")
set_tests_properties(BatchSlurm.ArrayMergeCancelAndResubmit PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 900 LABELS slurm RUN_SERIAL TRUE)
