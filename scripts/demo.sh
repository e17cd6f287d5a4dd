#!/usr/bin/env bash
# The README's main command: install what is missing, build Release, run the main job on the
# embedded data and print where its report is.
#   scripts/demo.sh [--out DIR]     (default: demo-out/)
set -euo pipefail
cd "$(dirname "$0")/.."
out=demo-out
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    -h|--help) sed -n '2,4p' "$0"; exit 0 ;;
    *) echo "demo.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done

scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)" --target meshgrad_cli
mg=build/bin/meshgrad
mkdir -p "$out"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}

# Until the face model lands (issues 5-7), the main job is the engine's toy regression.
"$mg" toy --out "$out/toy"
echo "demo: report at $out/toy/report.md"
