#!/usr/bin/env bash
# Installs the Debian packages meshgrad builds against, and only those that are missing.
# Safe to run twice: when everything is present it touches nothing.
#   scripts/install-deps.sh            build + test dependencies
#   scripts/install-deps.sh --bench    also Google Benchmark and the PyTorch peer's packages
#   scripts/install-deps.sh --fuzz     also clang + libFuzzer runtime (for scripts/fuzz.sh)
set -euo pipefail

pkgs=(cmake g++ make ninja-build libeigen3-dev libopenblas-openmp-dev libopenmesh-dev nlohmann-json3-dev doctest-dev libstb-dev
      pybind11-dev python3-dev python3-numpy python3-pytest   # the Python module (docs/python.md)
      chromium python3-pil  # the browser test of report.html (docs/evaluation.md; chromium: ~80 MB download)
      libopenmpi-dev openmpi-bin)  # data-parallel training under mpirun (docs/scale-out.md)
# npm fetches three.js for report.html at configure time (cmake/ThreeJs.cmake). A nodejs from
# NodeSource already brings npm and conflicts with Debian's npm package, so it is asked for only
# when no npm is on PATH.
command -v npm >/dev/null || pkgs+=(npm)
for arg in "$@"; do
  case "$arg" in
    --bench) pkgs+=(libbenchmark-dev python3-torch python3-numpy libopenblas0-openmp libjemalloc2) ;;
    --fuzz) pkgs+=(clang libclang-rt-dev libomp-dev) ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "install-deps.sh: unknown option '$arg' (expected --bench or --fuzz)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps.sh: installing ${missing[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps.sh: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
