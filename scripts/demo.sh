#!/usr/bin/env bash
# The README's main command: install what is missing, build Release, run the main job on the
# embedded data (synth -> prepare -> train all stages -> eval) and print where its report is.
#   scripts/demo.sh [--out DIR] [--seed S]     (default: demo-out/, seed 1: data, augmentation, training)
set -euo pipefail
cd "$(dirname "$0")/.."
out=demo-out
seed=1
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift ;;
    --seed) seed="$2"; shift ;;
    -h|--help) sed -n '2,4p' "$0"; exit 0 ;;
    *) echo "demo.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
  shift
done

start=$(date +%s)
scripts/build-cli.sh
mg=build/bin/meshgrad
mkdir -p "$out"
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}

# The engine on its own first: a small MLP on a toy regression, printing the falling loss (seconds).
"$mg" toy --out "$out/toy"

# The embedded ICT face model at reduced resolution, with synth's performer variation (its
# defaults: all 100 identity modes, intensity jitter 0.3, jaw hinge 15 degrees; docs/data.md):
# 60 identities x 20 expressions, the last 10 identities for test, 2000 augmented identities
# (docs/model.md: sizing of the demo), each coefficient with a random sign (docs/data.md, "Signed
# augmentation": the augmented identities fill the training identities' span, not one cone of it).
t0=$(date +%s)
"$mg" synth --out "$out/synth" --identities 60 --expressions 20 --vertices 1000 --seed "$seed" --quiet
"$mg" prepare --data "$out/synth" --layout fwh --out "$out/prep" --test-identities 10 --augment 2000 --augment-signs random --seed "$seed" --quiet
t1=$(date +%s)
# Table 1's learned rows: ours (configs/demo.json), then MeshAE (COMA's autoencoder,
# configs/demo_coma.json) and the ablations with about a third of the main run's epochs
# (configs/demo_wo_*.json). On this data a training step gains only 1.26x from a second thread
# (docs/evaluation.md, "The demo's schedule"), so the runs go two at a time with the cores split
# between them: ours in one lane, showing its progress, the other four one after another in the
# other. Each run is deterministic for its thread count, which its run folder records.
lanes=2
threads=$(( $(nproc) / lanes ))
[ "$threads" -ge 1 ] || threads=1
train_row() {  # NAME CONFIG RUN_DIR [--quiet]
  local ta
  ta=$(date +%s)
  OMP_NUM_THREADS=$threads "$mg" train --prep "$out/prep" --config "$2" --out "$3" --seed "$seed" "${@:4}" || return 1
  echo "demo: $1 trained in $(( $(date +%s) - ta )) s ($threads thread(s))"
}
# Background jobs of a script ignore Ctrl-C: stop them with it.
trap 'trap - INT TERM; kill 0 2>/dev/null; exit 130' INT TERM
train_row ours configs/demo.json "$out/run" &
ours_pid=$!
(
  for ab in coma wo_fusion wo_dr wo_both; do
    train_row "$ab" "configs/demo_$ab.json" "$out/run_$ab" --quiet || exit 1
  done
) &
rows_pid=$!
if ! wait "$ours_pid"; then
  pkill -TERM -P "$rows_pid" 2>/dev/null || true
  kill "$rows_pid" 2>/dev/null || true
  echo "demo: training ours failed (its message is above)" >&2
  exit 1
fi
if ! wait "$rows_pid"; then
  echo "demo: training a Table 1 row failed (its message is above)" >&2
  exit 1
fi
trap - INT TERM
t2=$(date +%s)
echo "demo: data $((t1 - t0)) s, training $((t2 - t1)) s"
runs=(--run "$out/run")
for ab in coma wo_fusion wo_dr wo_both; do runs+=(--run "$out/run_$ab"); done

if "$mg" eval --help >/dev/null 2>&1; then
  # --fit-codes 50 --fit-lr 0.4 --fit-loss both: also our model with its codes fitted to each test
  # mesh, as the baselines fit theirs, with the authors' fitting step: once on the features (the
  # authors' objective), once on the vertices (ALS's) (docs/evaluation.md, "Fitted codes").
  # --baselines pca: a whole-face PCA with as many components as MeshAE's latent (COMA's own comparison);
  # flame: the FLAME-style model trained on the same meshes (docs/baselines.md).
  "$mg" eval "${runs[@]}" --prep "$out/prep" --baselines bilinear,linear,pca,flame --fit-codes 50 --fit-lr 0.4 \
    --fit-loss both --out "$out/report"
  # Table 1 itself (authors' protocol, means, medians and intervals), so the result is on the screen.
  sed -n '/^## Table 1 (authors/,/^- E_avd/p' "$out/report/report.md" | grep '^|' || true
  echo "demo: report at $out/report/report.md"
else
  echo "demo: (meshgrad eval is not built yet; final validation losses per stage are in $out/run/<stage>/log.jsonl)"
  for s in id exp fusion e2e; do tail -n 1 "$out/run/$s/log.jsonl" | cut -c 1-300; done
fi
echo "demo: trained model at $out/run/final.safetensors (run directory $out/run)"
echo "demo: total $(( $(date +%s) - start )) s"
