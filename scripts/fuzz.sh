#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, AddressSanitizer + UndefinedBehaviorSanitizer) in
# build-fuzz and runs each for SECONDS (default 30) on a seed corpus generated here.
#   scripts/fuzz.sh [SECONDS]
# Environment: FUZZERS="image pts model model_text" (which to run), JOBS (build parallelism, default 2),
# FUZZ_BUILD (build folder, default build-fuzz), FUZZ_ARGS (extra libFuzzer flags).
# Findings are written to $FUZZ_BUILD/artifacts/<fuzzer>/; the exit status is non-zero when a
# fuzzer found a crash. The growing corpus is kept in $FUZZ_BUILD/corpus/<fuzzer>/.
set -euo pipefail

seconds="${1:-30}"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FUZZ_BUILD:-$root/build-fuzz}"
fuzzers="${FUZZERS:-image pts model model_text scene}"
jobs="${JOBS:-2}"

if ! command -v clang++ >/dev/null; then
  echo "fuzz.sh: clang++ not found (Debian packages: clang libclang-rt-14-dev)" >&2
  exit 2
fi

CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DFACETWEEN_BUILD_FUZZERS=ON -DFACETWEEN_SANITIZE=address,undefined \
  -DFACETWEEN_BUILD_TESTS=OFF -DFACETWEEN_BUILD_BENCH=OFF -DFACETWEEN_BUILD_VIEWER=OFF >/dev/null
targets=(fuzz_make_seeds)
for f in $fuzzers; do targets+=("fuzz_$f"); done
build_start=$SECONDS
ninja -C "$build" -j "$jobs" "${targets[@]}"
echo "fuzz.sh: built in $((SECONDS - build_start)) s"

seeds="$build/seeds"
rm -rf "$seeds"
ASAN_OPTIONS=detect_leaks=0 "$build/fuzz/fuzz_make_seeds" "$seeds"

status=0
for f in $fuzzers; do
  corpus="$build/corpus/$f"
  artifacts="$build/artifacts/$f"
  mkdir -p "$corpus" "$artifacts"
  echo "== fuzz_$f for ${seconds}s (corpus $corpus)"
  # shellcheck disable=SC2086
  if ! UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
       "$build/fuzz/fuzz_$f" -max_total_time="$seconds" -rss_limit_mb=2560 -timeout=20 \
       -print_final_stats=1 -artifact_prefix="$artifacts/" ${FUZZ_ARGS:-} \
       "$corpus" "$seeds/$f" 2>"$build/fuzz_$f.log"; then
    echo "fuzz_$f: FAILED, see $build/fuzz_$f.log and $artifacts/" >&2
    status=1
  fi
  grep -E "^#[0-9]+.*(DONE|pulse)|stat::|cov:" "$build/fuzz_$f.log" | tail -n 8 || true
done
exit $status
