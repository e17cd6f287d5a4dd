#!/usr/bin/env bash
# Installs what is missing and builds the Release CLI in build/ (build/bin/meshgrad): the first step
# of scripts/demo.sh and scripts/table2.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
generator=()
[ -f build/CMakeCache.txt ] || generator=(-G Ninja)  # as scripts/test.sh: Ninja for a new folder
cmake -S . -B build "${generator[@]}" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)" --target meshgrad_cli
