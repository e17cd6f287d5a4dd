#!/usr/bin/env bash
# The README's test command: install what is missing, configure, build, run the whole suite.
#   scripts/test.sh              Release build in build/, every test
#   scripts/test.sh --sanitize   ASan + UBSan build in build-sanitize/, every test
#   scripts/test.sh -R REGEX     only the tests whose name matches (passed on to ctest; also -E)
#   scripts/test.sh --targets test_autograd,test_mesh   build only these targets (their tests are the
#                                only ones ctest discovers; CI's sanitizer subset)
set -euo pipefail
cd "$(dirname "$0")/.."

build=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
ctest_args=()
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    # -O1 -g1 (line tables, enough for the reports' stack traces): -O2 -g took 6 min 49 s to build
    # CI's sanitizer subset, this 3 min 43 s (docs/reliability.md).
    --sanitize) build=build-sanitize
      cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" -DMESHGRAD_SANITIZE=ON) ;;
    -R|-E|-L) ctest_args+=("$1" "$2"); shift ;;
    --targets) IFS=, read -r -a targets <<<"$2"; shift ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "test.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done

scripts/install-deps.sh
jobs=$(nproc)
# Ninja for a new build folder (it schedules the two cores better than Make); a folder configured
# earlier keeps the generator it has.
generator=()
[ -f "$build/CMakeCache.txt" ] || generator=(-G Ninja)
cmake -S . -B "$build" "${generator[@]}" "${cmake_args[@]}" >/dev/null
cmake --build "$build" -j "$jobs" ${targets[@]:+--target "${targets[@]}"}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
# ctest runs two tests at once on two cores, each with two OpenMP threads: threads that spin while
# they wait take the cores from the other test. Waiting threads sleep instead, which halves the
# suite's time (bench/README.md, "Fresh clones"); results do not depend on it.
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
# Leak checking stays on; tests/lsan.supp holds the (library-internal) reports we accept, each with its reason.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/lsan.supp:print_suppressions=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
cd "$build"
ctest --output-on-failure -j "$jobs" "${ctest_args[@]}"
