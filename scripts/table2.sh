#!/usr/bin/env bash
# The paper's Table 2 (§4.4, expression extrapolation) in one command: COMA-style sequences from the
# embedded ICT model, one fold per sequence (train on every subject's other 11, test on it), ours
# (z_id 4 + z_exp 4), COMA's autoencoder (latent 8) and the baselines at 8 + 8, pooled by
# `meshgrad crossval` into OUT/report/table2.md (docs/evaluation.md, "Table 2").
#   scripts/table2.sh [--out DIR] [--seed S] [--folds N] [--baselines LIST]
#     default: table2-out/, seed 1, all 12 folds, the baselines linear,flame
# A fold whose eval finished is kept; an unfinished one is made again, so a killed run resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
out=table2-out
seed=1
folds=12
baselines=linear,flame
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --seed) seed="$2"; shift ;;
    --folds) folds="$2"; shift ;;
    --baselines) baselines="$2"; shift ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "table2.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done
case "$folds" in
  ''|*[!0-9]*) echo "table2.sh: --folds must be a number in 1..12, got '$folds'" >&2; exit 2 ;;
esac
if [ "$folds" -lt 1 ] || [ "$folds" -gt 12 ]; then
  echo "table2.sh: --folds must be a number in 1..12, got '$folds'" >&2
  exit 2
fi

start=$(date +%s)
scripts/build-cli.sh
mg=build/bin/meshgrad
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
mkdir -p "$out"

# COMA's 12 subjects x 12 sequences, each sequence 8 frames from the neutral to the apex and back,
# at the demo's 1000 vertices (docs/data.md, "COMA-style sequences"; COMA itself has 5023 vertices
# and ~140 frames a sequence: both are what the hour on 2 cores scales down).
"$mg" synth --layout coma --out "$out/data" --identities 12 --expressions 12 --frames 8 --vertices 1000 \
  --seed "$seed" --quiet
mapfile -t sequences < <(find "$out/data" -mindepth 2 -maxdepth 2 -type d -printf '%f\n' | sort -u)
evals=()
for ((f = 0; f < folds; f++)); do
  seq=${sequences[$f]}
  dir="$out/fold_$seq"
  evals+=(--fold "$dir/eval")
  if [ -f "$dir/eval/metrics.json" ]; then
    echo "table2: fold $((f + 1))/$folds ($seq) done earlier, kept" >&2
    continue
  fi
  rm -rf "$dir"
  t0=$(date +%s)
  # 500 augmented identities from the 12 subjects (signed, as the demo's), the fold's sequence out.
  "$mg" prepare --data "$out/data" --layout coma --out "$dir/prep" --test-expressions "$seq" --augment 500 \
    --augment-signs random --seed "$seed" --quiet
  "$mg" train --prep "$dir/prep" --config configs/table2.json --out "$dir/run" --seed "$seed" --quiet
  "$mg" train --prep "$dir/prep" --config configs/table2_coma.json --out "$dir/run_coma" --seed "$seed" --quiet
  "$mg" eval --run "$dir/run" --run "$dir/run_coma" --prep "$dir/prep" --baselines "$baselines" \
    --baseline-ranks 8,8 --out "$dir/eval" --quiet >/dev/null
  echo "table2: fold $((f + 1))/$folds ($seq) in $(( $(date +%s) - t0 ))s" >&2
done
report=$("$mg" crossval "${evals[@]}" --out "$out/report")
cat "$report"
echo "table2: $(( $(date +%s) - start ))s; the table is $report" >&2
