#!/usr/bin/env bash
# The claims across data we did not tune to (docs/evaluation.md, "Sweep"): the demo's pipeline on
# synth settings away from the demo's, one change at a time, each trained with the same config and
# evaluated as the demo is (authors' protocol), ours against the bilinear model and the linear
# composite. The demo's own setting is the one the config was tuned on. Writes OUT/sweep.md and
# OUT/sweep.json; a setting whose eval finished is kept, so a killed sweep resumes.
#   scripts/sweep.sh [--out DIR] [--config FILE] [--settings "demo e12 ..."]
#       (default sweep-out/, configs/demo.json, every setting below)
set -euo pipefail
cd "$(dirname "$0")/.."
out=sweep-out
config=configs/demo.json
settings="demo e12 e30 jitter0 hinge0 modes30 seed2"
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --config) config="$2"; shift ;;
    --settings) settings="$2"; shift ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "sweep.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done
[ -f "$config" ] || { echo "sweep.sh: --config: no file '$config'" >&2; exit 2; }
# Each setting's synth options: the demo's (60 identities x 20 expressions at 1000 vertices, all 100
# identity modes, intensity jitter 0.3, jaw hinge 15 degrees, seed 1; docs/data.md) with one change.
# seed2 changes only the data's seed; augmentation and training keep the demo's seed 1.
synth_args() {
  local e=20 seed=1 more=""
  case "$1" in
    demo) ;;
    e12) e=12 ;;
    e30) e=30 ;;
    jitter0) more="--intensity-jitter 0" ;;
    jitter6) more="--intensity-jitter 0.6" ;;
    hinge0) more="--jaw-hinge 0" ;;
    modes30) more="--identity-modes 30" ;;
    seed2) seed=2 ;;
    *) return 1 ;;
  esac
  echo "--identities 60 --vertices 1000 --expressions $e --seed $seed $more"
}
for s in $settings; do
  synth_args "$s" >/dev/null || { echo "sweep.sh: --settings: unknown setting '$s'" \
    "(demo e12 e30 jitter0 jitter6 hinge0 modes30 seed2)" >&2; exit 2; }
done

start=$(date +%s)
scripts/build-cli.sh
mg=build/bin/meshgrad
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}
mkdir -p "$out"

for s in $settings; do
  dir="$out/$s"
  if [ -f "$dir/eval/metrics.json" ]; then
    echo "sweep: $s done before, kept" >&2
    continue
  fi
  rm -rf "$dir"
  mkdir -p "$dir"
  t0=$(date +%s)
  read -r -a args <<<"$(synth_args "$s")"
  "$mg" synth --out "$dir/synth" "${args[@]}" --quiet
  "$mg" prepare --data "$dir/synth" --layout fwh --out "$dir/prep" --test-identities 10 --augment 2000 \
    --augment-signs random --seed 1 --quiet
  "$mg" train --prep "$dir/prep" --config "$config" --out "$dir/run" --seed 1 --quiet
  "$mg" eval --run "$dir/run" --prep "$dir/prep" --baselines bilinear,linear --out "$dir/eval.tmp" \
    --quiet >/dev/null
  rm -rf "$dir/eval" && mv "$dir/eval.tmp" "$dir/eval"
  echo "sweep: $s in $(( $(date +%s) - t0 )) s" >&2
done
python3 scripts/sweep_table.py --out "$out" --config "$config" $settings
echo "sweep: $(( $(date +%s) - start )) s; the table is $out/sweep.md" >&2
