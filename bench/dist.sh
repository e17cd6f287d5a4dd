#!/usr/bin/env bash
# Data parallelism on this machine: bench_dist as 1 process x 2 threads (A) against mpirun -np 2 x
# 1 thread (B, and B with --shard-optimizer), alternating A B A B; the PyTorch peer the same way
# (bench/peer/torch_ddp.py: DDP over gloo) when torch is installed; a pure gradient allreduce; the
# inputs of docs/scale-out.md's scaling model; and the "dist" section of bench/RESULTS.md.
#
#   bench/dist.sh [--reps N] [--cases "e2e id"] [--vertices 0] [--batch 16] [--warmup W] [--steps S]
#                 [--no-peer] [--peer-cases "e2e id"] [--peer-reps N] [--no-scale] [--no-write] [--out DIR]
#                 [--no-build]
#                 [--scale-config configs/paper.json] [--scale-vertices 11510] [--scale-batches "1 2 8 16"]
# --batch is the global batch. --peer-cases / --peer-reps (default: every case, --reps) limit the
# peer, whose DDP step on loopback can take many times ours. --scale-*: the paper config's arena
# size at its vertex count and its 1-process step at the per-rank batches that a global batch of 16
# gives 1, 2, 8 and 16 ranks, on a triangulated grid stand-in of that vertex count
# (bench/bench_net.hpp). BUILD=DIR picks the build directory (default build-bench); --no-build
# uses the bench_dist and bench_step already in it.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cmd="bench/dist.sh $*"
reps=3 cases="e2e id" peer_cases="" peer_reps="" vertices=0 batch=16 warmup=1 steps=3 peer=1 scale=1 write=1 out="" rebuild=1
scale_config="$root/configs/paper.json" scale_vertices=11510 scale_batches="1 2 8 16"
while [ $# -gt 0 ]; do
  case "$1" in
    --reps) reps=$2; shift ;;
    --cases) cases=$2; shift ;;
    --vertices) vertices=$2; shift ;;
    --batch) batch=$2; shift ;;
    --warmup) warmup=$2; shift ;;
    --steps) steps=$2; shift ;;
    --no-peer) peer=0 ;;
    --peer-cases) peer_cases=$2; shift ;;
    --peer-reps) peer_reps=$2; shift ;;
    --no-scale) scale=0 ;;
    --scale-config) scale_config=$2; shift ;;
    --scale-vertices) scale_vertices=$2; shift ;;
    --scale-batches) scale_batches=$2; shift ;;
    --no-write) write=0 ;;
    --no-build) rebuild=0 ;;
    --out) out=$2; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "dist.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

peer_cases=${peer_cases:-$cases} peer_reps=${peer_reps:-$reps}
build=${BUILD:-$root/build-bench}
if [ $rebuild = 1 ]; then
  cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DMESHGRAD_BUILD_BENCH=ON >/dev/null
  nice cmake --build "$build" -j2 --target bench_dist bench_step >/dev/null
fi
ours="$build/bench/bench_dist"
mpi=$("$ours" --param-count --vertices 0 | sed -n 's/.*"mpi":\(true\|false\).*/\1/p')
if ! command -v mpirun >/dev/null || [ "$mpi" = false ]; then
  echo "dist.sh: needs mpirun and a bench_dist built with MPI (MESHGRAD_MPI); this one has mpi=$mpi" >&2
  exit 1
fi

py=${PEER_PYTHON:-/usr/bin/python3}
if [ $peer = 1 ] && ! "$py" -c "import torch, numpy" 2>/dev/null; then
  peer=0
  echo "dist.sh: PyTorch is not installed for $py (scripts/install-deps.sh --bench); skipping the peer." >&2
fi
jemalloc=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2
malloc_conf=${PEER_MALLOC_CONF-dirty_decay_ms:-1,muzzy_decay_ms:-1}
[ $peer = 0 ] || [ -e "$jemalloc" ] || { echo "dist.sh: $jemalloc missing (the peer's allocator, bench/README.md)" >&2; exit 1; }

# OpenMPI as root on one machine: shared memory only, no single-copy (no CMA in containers).
mpi_run=(mpirun --allow-run-as-root --oversubscribe --mca btl self,vader --mca btl_vader_single_copy_mechanism none)
clean_env=(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE)
one() { "${clean_env[@]}" OMP_NUM_THREADS=2 "$ours" --threads 2 "$@"; }
two() { "${clean_env[@]}" "${mpi_run[@]}" -x OMP_NUM_THREADS=1 -np 2 "$ours" --threads 1 "$@"; }
# A peer run that fails or hangs (a DDP rank that dies leaves the other waiting) is reported and
# skipped rather than ending the run: ours are the measurements this script exists for.
run_peer() {
  "${clean_env[@]}" LD_PRELOAD="$jemalloc" MALLOC_CONF="$malloc_conf" OMP_NUM_THREADS="$1" \
    timeout "${PEER_TIMEOUT:-900}" "$py" "$root/bench/peer/torch_ddp.py" --threads "$1" --nproc "$2" "${@:3}" ||
    echo "dist.sh: the peer ($2 x $1, ${*:3}) failed or timed out (exit $?); skipped" >&2
}
tag() { sed "s/}$/, \"rep\": $1, \"setup\": \"$2\"}/"; }

work=${out:-$(mktemp -d /tmp/meshgrad-dist.XXXXXX)}
mkdir -p "$work"
log="$work/results.jsonl"
: >"$log"
echo "dist.sh: JSON lines in $log" >&2
cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
cores=$(nproc)
avx512=$(grep -q avx512f /proc/cpuinfo && echo true || echo false)
peer_json=$([ $peer = 1 ] && echo true || echo false)
echo "{\"command\": \"$cmd\", \"date\": \"$(date -u +%Y-%m-%dT%H:%MZ)\", \"cpu\": \"$cpu\", \"cores\": $cores, \"avx512\": $avx512, \"mpirun\": \"$(mpirun --version 2>&1 | head -1)\", \"reps\": $reps, \"peer\": $peer_json, \"warmup\": $warmup, \"steps\": $steps, \"load\": \"$(cut -d' ' -f1-3 /proc/loadavg)\"}" >>"$log"

graph="$work/graph_$vertices.safetensors"
[ $peer = 0 ] || "$build/bench/bench_step" --vertices "$vertices" --export-graph "$graph" >&2
common=(--vertices "$vertices" --batch "$batch" --warmup "$warmup" --steps "$steps")
for c in $cases; do
  for r in $(seq 1 "$reps"); do
    "$build/bench/bench_step" --spin | sed "s/}$/, \"before\": \"$c\"}/" | tee -a "$log" >&2
    one --case "$c" "${common[@]}" | tag "$r" "1x2" | tee -a "$log" >&2
    two --case "$c" "${common[@]}" | tag "$r" "2x1" | tee -a "$log" >&2
    two --case "$c" "${common[@]}" --shard-optimizer | tag "$r" "2x1 shard" | tee -a "$log" >&2
    if [ $peer = 1 ] && [ "$r" -le "$peer_reps" ] && [[ " $peer_cases " == *" $c "* ]]; then
      run_peer 2 1 --graph "$graph" --case "$c" --batch "$batch" --warmup "$warmup" --steps "$steps" | tag "$r" "1x2" | tee -a "$log" >&2
      run_peer 1 2 --graph "$graph" --case "$c" --batch "$batch" --warmup "$warmup" --steps "$steps" | tag "$r" "2x1" | tee -a "$log" >&2
    fi
  done
done
two --allreduce --vertices "$vertices" --reps 5 | tag 1 "2x1" | tee -a "$log" >&2

if [ $scale = 1 ]; then  # docs/scale-out.md's inputs: the paper network's size, its step per rank batch
  one --param-count --config "$scale_config" --vertices "$scale_vertices" | tee -a "$log" >&2
  two --allreduce --config "$scale_config" --vertices "$scale_vertices" --reps 3 | tag 1 "scale 2x1" | tee -a "$log" >&2
  for b in $scale_batches; do
    one --case e2e --config "$scale_config" --vertices "$scale_vertices" --batch "$b" --warmup 1 --steps "$steps" |
      tag 1 "scale 1x2" | tee -a "$log" >&2
  done
fi

"$py" "$root/bench/dist_table.py" "$log" "$root/bench/RESULTS.md" $([ $write = 1 ] || echo --no-write)
