#!/usr/bin/env bash
# Builds the test suite with AddressSanitizer + UndefinedBehaviorSanitizer (GCC, RelWithDebInfo
# at -O1, -g1: the line tables a report's stack needs, without the full debug information that
# made the build slower) in build-asan and runs it; any sanitizer report fails the test that
# triggers it.
#   scripts/sanitize.sh [CTEST_ARGS...]
# Environment: ASAN_BUILD (build folder, default build-asan), JOBS (build and test parallelism,
# default 2), ASAN_EXCLUDE (a ctest -E regex replacing the default exclusions below).
# Leak reports from system libraries are suppressed by scripts/sanitizers/lsan.supp (each entry
# says why); docs/FUZZING.md, "Sanitizer build", has the details.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${ASAN_BUILD:-$root/build-asan}"
jobs="${JOBS:-2}"

cmake -S "$root" -B "$build" -G Ninja \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DFACETWEEN_SANITIZE=address,undefined -DFACETWEEN_BUILD_BENCH=OFF >/dev/null
build_start=$SECONDS
ninja -C "$build" -j "$jobs"
echo "sanitize: built in $((SECONDS - build_start)) s"
tests_start=$SECONDS

# halt_on_error: the first report ends the process (the test then fails); abort_on_error off so
# the exit code is ASan's (1) and not a core dump. detect_leaks: LeakSanitizer at exit.
# UBSan: every check is fatal already (-fno-sanitize-recover=all in CMakeLists.txt).
export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:abort_on_error=0:detect_stack_use_after_return=0:check_initialization_order=1:strict_init_order=1${ASAN_EXTRA:+:$ASAN_EXTRA}"
export LSAN_OPTIONS="suppressions=$root/scripts/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"

# Excluded, and why (everything else runs):
#   package_consumer: installs the (instrumented) static libraries and links a consumer project
#     built without -fsanitize, which lacks the sanitizer runtime: a link failure by design.
#   ViewerTest.ScreenshotMatchesTheOffscreenRenderer, ViewerTest.ViewOfTwoPhotosRunsInMemory...
#   and ViewerTest.ThePhotoViewShowsTheFaceInThePhoto:
#     the three tests that open the viewer's window under Xvfb, run below without leak detection
#     only. At exit LeakSanitizer finds 2 x 56 (+ 128) bytes allocated from code it cannot map to
#     any module ("<unknown module>": by all signs a library of the GLX/Mesa stack under Xvfb,
#     unloaded again), so no suppression can name it; ASan and UBSan still check the runs.
#   BatchSlurm.ArrayMergeCancelAndResubmit: the cluster test (scripts/slurm_local.sh, 24 pair jobs
#     through Slurm's daemons); the batch code it drives runs under the sanitizers in batch_test
#     (manifest, shards, failures, resume after SIGKILL), so here it would only add minutes.
window_tests='ViewerTest\.(ScreenshotMatchesTheOffscreenRenderer|ViewOfTwoPhotosRunsInMemoryAndWritesNothing|ThePhotoViewShowsTheFaceInThePhoto)'
exclude="${ASAN_EXCLUDE:-^(package_consumer|BatchSlurm\..*|$window_tests)\$}"
# LeakSanitizer's own tracer (the thread that stops the others to scan them at exit) crashes now
# and then: "Tracer caught signal 11 ... LeakSanitizer has encountered a fatal error", exit code
# 1, after a test that passed (a fault of the sanitizer runtime, reported upstream as
# google/sanitizers#1353; no leak report, nothing found). A failed test whose output shows exactly
# that, and only such tests, run once more; any other failure, a leak report included, stands.
tracer_crash='LeakSanitizer has encountered a fatal error'
log="$build/Testing/sanitize-ctest.log"
mkdir -p "$build/Testing"
status=0
ctest --test-dir "$build" --output-on-failure -j "$jobs" -E "$exclude" "$@" 2>&1 | tee "$log" ||
  status=1
if [ $status -ne 0 ] && [ -s "$build/Testing/Temporary/LastTestsFailed.log" ]; then
  crashed=() other=()
  while IFS=: read -r _ name; do
    # The failed test's block: from its result line to the next test's start or result line.
    if awk -v name="$name" -v sign="$tracer_crash" '
        index($0, "Test #") && index($0, ": " name " ") && index($0, "***") { inside = 1; next }
        inside && ($0 ~ /^ *Start +[0-9]+: / || $0 ~ /^ *[0-9]+\/[0-9]+ Test +#/) { inside = 0 }
        inside && index($0, sign) { found = 1 }
        END { exit !found }' "$log"; then
      crashed+=("$name")
    else
      other+=("$name")
    fi
  done <"$build/Testing/Temporary/LastTestsFailed.log"
  if [ ${#other[@]} -eq 0 ] && [ ${#crashed[@]} -gt 0 ]; then
    echo "sanitize: LeakSanitizer's tracer crashed at exit in ${crashed[*]}; running them once more"
    status=0
    ctest --test-dir "$build" --output-on-failure --rerun-failed || status=1
  fi
fi
if [ -z "${ASAN_EXCLUDE:-}" ] && [ $# -eq 0 ]; then
  ASAN_OPTIONS="${ASAN_OPTIONS/detect_leaks=1/detect_leaks=0}" \
    ctest --test-dir "$build" --output-on-failure -R "^$window_tests\$" ||
    status=1
fi
echo "sanitize: tests ran in $((SECONDS - tests_start)) s"
exit $status
