#!/usr/bin/env bash
# The README's test command: install what is missing, configure, build, run the whole suite.
#   scripts/test.sh              Release build in build/, every test
#   scripts/test.sh --sanitize   ASan + UBSan build in build-sanitize/, every test
#   scripts/test.sh -R REGEX     only the tests whose name matches (passed on to ctest)
set -euo pipefail
cd "$(dirname "$0")/.."

build=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
ctest_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --sanitize) build=build-sanitize; cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DMESHGRAD_SANITIZE=ON) ;;
    -R|-E|-L) ctest_args+=("$1" "$2"); shift ;;
    -h|--help) sed -n '2,5p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done

scripts/install-deps.sh
jobs=$(nproc)
cmake -S . -B "$build" "${cmake_args[@]}" >/dev/null
cmake --build "$build" -j "$jobs"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
# ASan's leak checker cannot follow libgomp's thread pool; leaks are still reported at exit otherwise.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
cd "$build"
ctest --output-on-failure -j "$jobs" "${ctest_args[@]}"
