#!/usr/bin/env bash
# The paper's Table 3 (§4.5, what DR augmentation buys) in one command, on the demo's data: the same
# network and schedule (configs/table3.json) trained on four training sets, all tested on the demo's
# 10 test identities: original (no augmentation), DR-augmented with the paper's polar coefficients
# (m = 5, all >= 0), DR-augmented with signed coefficients, and the original combined with a second
# population (40 identities made in DR space, another seed; standing in for Bosphorus). One
# `meshgrad eval` puts the four in one table: OUT/report/report.md (docs/evaluation.md, "Table 3").
#   scripts/table3.sh [--out DIR] [--seed S]     (default table3-out/, seed 1)
set -euo pipefail
cd "$(dirname "$0")/.."
out=table3-out
seed=1
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --seed) seed="$2"; shift ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "table3.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done
start=$(date +%s)
scripts/build-cli.sh
mg=build/bin/meshgrad
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
mkdir -p "$out"

# The demo's data (60 identities x 20 expressions, 1000 vertices), and the second population: 40
# identities whose identity offsets are drawn in DR space (synth --identity-space dr), seed + 100.
"$mg" synth --out "$out/data" --identities 60 --expressions 20 --vertices 1000 --seed "$seed" --quiet
"$mg" synth --out "$out/second" --identities 40 --expressions 20 --vertices 1000 --seed $((seed + 100)) \
  --identity-space dr --quiet
# The combination: the second population first (Tester_1..40), the demo's after it (Tester_41..100),
# so that the last 10, the test split, are the demo's own test identities.
rm -rf "$out/combined"
mkdir -p "$out/combined"
for i in $(seq 1 40); do ln -s "$(realpath "$out/second/Tester_$i")" "$out/combined/Tester_$i"; done
for i in $(seq 1 60); do ln -s "$(realpath "$out/data/Tester_$i")" "$out/combined/Tester_$((i + 40))"; done
cp "$out/data/front_face.txt" "$out/combined/"

prep() {  # NAME DATA ARGS...: a PREP with the demo's split (the last 10 identities are test)
  local name=$1 data=$2
  shift 2
  "$mg" prepare --data "$data" --layout fwh --out "$out/prep_$name" --test-identities 10 --seed "$seed" --quiet "$@"
}
prep original "$out/data"
prep polar "$out/data" --augment 2000
prep signed "$out/data" --augment 2000 --augment-signs random
prep combined "$out/combined"
runs=()
for name in original polar signed combined; do
  t0=$(date +%s)
  "$mg" train --prep "$out/prep_$name" --config configs/table3.json --out "$out/run_$name" --seed "$seed" --quiet
  echo "table3: $name trained in $(( $(date +%s) - t0 ))s" >&2
  runs+=(--run "$out/run_$name")
done
# Every run on the same test meshes (the original PREP's test identities); each run keeps its own
# reference and normalisation. Rows are labelled "Ours (run_NAME)".
"$mg" eval "${runs[@]}" --prep "$out/prep_original" --baselines none --out "$out/report" --quiet >/dev/null
echo "table3: $(( $(date +%s) - start ))s; the table is $out/report/report.md" >&2
sed -n '/^## Table 1 (authors/,/^- E_avd/p' "$out/report/report.md"
