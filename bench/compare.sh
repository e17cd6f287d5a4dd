#!/usr/bin/env bash
# Side by side: our DrNet training step (bench_step) against the PyTorch peer
# (bench/peer/torch_drnet.py; the coma case: bench/peer/torch_coma.py) on the same graph,
# alternating A B A B, and the table in the "compare" section of bench/RESULTS.md (a run of
# only the coma case: the "compare-coma" section). See bench/README.md.
#
#   bench/compare.sh [--install] [--reps N] [--cases "id exp fusion e2e cheb coma"] [--vertices "0 2000"]
#                    [--batches "1 16"] [--threads 2] [--warmup W] [--steps S] [--no-memory]
#                    [--roofline] [--no-bounds] [--no-write] [--out DIR]
#   bench/compare.sh --check     the peers are the same networks: first-step losses, gradient norms
#                                and the loss after one optimiser step, ours vs torch (exit 1 if not)
# --vertices: 0 = the ICT face graph (9409), N = decimated to about N vertices.
# --install: scripts/install-deps.sh --bench first. Without torch the peer is skipped (said so).
# Default cases: the first five; coma only when asked. The memory rows (e2e) are skipped when
# coma is the only case. After the cases, bench_roofline --bounds measures the GEMM and triad rates
# and each case's roofline bound from its own step's counts; the table gives ours / bound beside the
# peer's ratio (bench/README.md, "Roofline bound"; --no-bounds skips it).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cmd="bench/compare.sh $*"
install=0 reps=3 cases="id exp fusion e2e cheb" vertices="0 2000" batches="1 16" threads=2
warmup=2 steps=5 memory=1 roofline=0 bounds=1 write=1 out="" check=0
while [ $# -gt 0 ]; do
  case "$1" in
    --install) install=1 ;;
    --reps) reps=$2; shift ;;
    --cases) cases=$2; shift ;;
    --vertices) vertices=$2; shift ;;
    --batches) batches=$2; shift ;;
    --threads) threads=$2; shift ;;
    --warmup) warmup=$2; shift ;;
    --steps) steps=$2; shift ;;
    --no-memory) memory=0 ;;
    --roofline) roofline=1 ;;
    --no-bounds) bounds=0 ;;
    --no-write) write=0 ;;
    --out) out=$2; shift ;;
    --check) check=1 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "compare.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done

[ $install = 1 ] && "$root/scripts/install-deps.sh" --bench

build="$root/build-bench"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DMESHGRAD_BUILD_BENCH=ON >/dev/null
targets="bench_step"
if [ $roofline = 1 ] || [ $bounds = 1 ]; then targets="$targets bench_roofline"; fi
nice cmake --build "$build" -j2 --target $targets >/dev/null
ours="$build/bench/bench_step"

# The peer runs on Debian's python3 (python3-torch), whatever python3 a shell's PATH prefers.
py=${PEER_PYTHON:-/usr/bin/python3}
peer=1
if ! "$py" -c "import torch, numpy" 2>/dev/null; then
  peer=0
  echo "compare.sh: PyTorch is not installed for $py (python3-torch); skipping the peer and running ours only." >&2
  echo "compare.sh: run with --install (or scripts/install-deps.sh --bench) for the comparison." >&2
fi
jemalloc=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2
[ -e "$jemalloc" ] || { echo "compare.sh: $jemalloc missing: the peer would measure glibc's page faults (PERF-NOTES); install libjemalloc2" >&2; [ $peer = 0 ] || exit 1; }
# PERF-NOTES "fair peer": OpenBLAS's own kernel choice (the environment pins it to Haswell), jemalloc.
# jemalloc 5.3's defaults still purge freed large blocks (the >= 8 MiB oversize arena), so torch kept
# paying first-touch page faults every step (torch.zeros of 14 MB: 31 ms, 0.34 ms with no decay);
# MALLOC_CONF keeps freed pages for reuse (PEER_MALLOC_CONF="" restores the defaults).
malloc_conf=${PEER_MALLOC_CONF-dirty_decay_ms:-1,muzzy_decay_ms:-1}
peer_env() { env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE LD_PRELOAD="$jemalloc" MALLOC_CONF="$malloc_conf" OMP_NUM_THREADS="$threads" "$@"; }
run_peer() { peer_env "$py" "$root/bench/peer/torch_drnet.py" --threads "$threads" "$@"; }
run_coma_peer() { peer_env "$py" "$root/bench/peer/torch_coma.py" --threads "$threads" "$@"; }
# Ours runs its GEMMs through the same OpenBLAS, so it gets the same kernel choice as the peer.
run_ours() { env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OMP_NUM_THREADS="$threads" "$ours" --threads "$threads" "$@"; }

if [ $check = 1 ]; then  # bench/README.md "Proof that the peer is the same network"
  [ $peer = 1 ] || { echo "compare.sh --check: needs PyTorch ($py)" >&2; exit 1; }
  work=${out:-$(mktemp -d /tmp/meshgrad-check.XXXXXX)}
  mkdir -p "$work"
  fail=0
  run_ours --vertices 300 --batch 2 --check "$work/drnet.safetensors" >/dev/null
  for sp in coo csr; do run_peer --check "$work/drnet.safetensors" --sparse "$sp" || fail=1; done
  # coma: a small mesh (1000 vertices: 3 levels, its 4th is out of the decimater's reach) and the
  # ICT face with all 4 levels
  for v in 1000 0; do
    run_ours --vertices "$v" --batch 2 --case coma --check "$work/coma_$v.safetensors" >/dev/null
    for sp in coo csr; do run_coma_peer --check "$work/coma_$v.safetensors" --sparse "$sp" || fail=1; done
  done
  [ $fail = 0 ] && echo "compare.sh --check: all match" >&2 || echo "compare.sh --check: MISMATCH (above)" >&2
  exit $fail
fi

work=${out:-$(mktemp -d /tmp/meshgrad-compare.XXXXXX)}
mkdir -p "$work"
log="$work/results.jsonl"
: >"$log"
echo "compare.sh: JSON lines in $log" >&2
echo "{\"command\": \"$cmd\", \"date\": \"$(date -u +%Y-%m-%dT%H:%MZ)\", \"cpu\": \"$(lscpu | sed -n 's/^Model name: *//p' | head -1)\", \"threads\": $threads, \"reps\": $reps, \"warmup\": $warmup, \"steps\": $steps}" >>"$log"
if [ $peer = 1 ]; then
  run_peer --blas | tee -a "$log" >&2
fi

for v in $vertices; do
  graph="$work/graph_$v.safetensors"
  gline=$(run_ours --vertices "$v" --export-graph "$graph")
  echo "$gline" | tee -a "$log" >&2
  V=$(echo "$gline" | sed -n 's/.*"V":\([0-9]*\).*/\1/p')
  for c in $cases; do
    if [ "$c" = coma ] && [ ! -e "$work/coma_$v.safetensors" ]; then  # the hierarchy, for torch_coma.py
      run_ours --vertices "$v" --export-coma "$work/coma_$v.safetensors" | tee -a "$log" >&2
    fi
    for b in $batches; do
      run_ours --spin | sed "s/}$/, \"before\": \"$c V$V B$b\"}/" | tee -a "$log" >&2
      for r in $(seq 1 "$reps"); do
        run_ours --vertices "$v" --case "$c" --batch "$b" --warmup "$warmup" --steps "$steps" | sed "s/}$/, \"rep\": $r}/" | tee -a "$log" >&2
        if [ $peer = 1 ] && [ "$c" = coma ]; then
          run_coma_peer --graph "$work/coma_$v.safetensors" --batch "$b" --warmup "$warmup" --steps "$steps" | sed "s/}$/, \"rep\": $r}/" | tee -a "$log" >&2
        elif [ $peer = 1 ]; then
          run_peer --graph "$graph" --case "$c" --batch "$b" --warmup "$warmup" --steps "$steps" | sed "s/}$/, \"rep\": $r}/" | tee -a "$log" >&2
        fi
      done
    done
  done
done

[ "$(echo $cases)" = coma ] && memory=0  # the memory rows are the e2e step's
if [ $memory = 1 ]; then  # peak RSS of an end-to-end step at the full face graph, each in a fresh process
  mem_v=${MEMORY_VERTICES:-0}
  graph="$work/graph_$mem_v.safetensors"
  [ -e "$graph" ] || run_ours --vertices "$mem_v" --export-graph "$graph" >&2
  for b in $batches; do
    run_ours --vertices "$mem_v" --case e2e --batch "$b" --warmup 1 --steps 2 --memory | sed 's/}$/, "memory": true}/' | tee -a "$log" >&2
    if [ $peer = 1 ]; then
      run_peer --graph "$graph" --case e2e --batch "$b" --warmup 1 --steps 2 --memory | sed 's/}$/, "memory": true}/' | tee -a "$log" >&2
    fi
  done
fi

if [ $bounds = 1 ]; then  # each case's roofline bound from its own step's counts (bench/README.md)
  env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OMP_NUM_THREADS="$threads" "$build/bench/bench_roofline" \
    --bounds "$work/bounds.jsonl" --cases "$cases" --vertices "$vertices" --batches "$batches" --threads "$threads" --reps "$reps"
  cat "$work/bounds.jsonl" >>"$log"
fi

if [ $roofline = 1 ]; then
  "$build/bench/bench_roofline" $([ $write = 1 ] || echo --no-write)
fi

"$py" "$root/bench/compare_table.py" "$log" "$root/bench/RESULTS.md" $([ $write = 1 ] || echo --no-write)
