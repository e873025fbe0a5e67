#!/usr/bin/env bash
# The README's main job: installs what is missing, builds, then runs `kestrel demo` (docs/demo.md):
# a synthetic town and flights, a small network trained with whole view + rotation augmentation +
# LSTM head, its int8 export, bit accuracy and float parity, and the simulated onboard computer.
# Everything lands in demo-out/ (or the folder given as the first argument).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-demo-out}"
tools/setup-debian.sh
printf '\n== release build (build/)\n'
cmake --preset release
cmake --build --preset release --target kestrel kestrel-fw-sim
printf '\n== kestrel demo --out %s\n' "$out"
start=$(date +%s)
build/bin/kestrel demo --out "$out"
echo "demo wall time: $(( $(date +%s) - start )) s (build not included); summary in $out/summary.md"
