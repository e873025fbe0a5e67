#!/usr/bin/env bash
# The peer benchmark (docs/benchmark.md): Kestrel against ONNX Runtime, OpenCV dnn and libtorch on
# the same network and input, interleaved, at 1 and 2 threads; writes OUT/peers.md and
# OUT/peers.json and prints the markdown.
#
#   bench/run_peers.sh [--model FILE] [--out DIR] [--repeat N] [any other kestrel_peers flag ...]
#
# Without --model it runs the three standard sizes one after the other, each generated into OUT
# (random weights, realistic activations) and reported in OUT/<size>/: the full GoogLeNet 224 +
# LSTM head ("full"), width 0.5 at 128 x 128 ("w050_128") and width 0.25 at 96 x 96 ("w025_96",
# the demo's size: what a small vehicle runs). Installs onnxruntime-node into bench/peers/node_modules from
# package-lock.json when it is missing (CPU binaries only), and builds what it needs in
# $KESTREL_BUILD_DIR (default build/, configured with `cmake --preset release`).
#
# --repeat N runs the whole set N times, into OUT/run<i>/<size>/ (with --model: OUT/run<i>/model/),
# and then prints the median and range over the runs (bench/peers_summary.py OUT).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=${KESTREL_BUILD_DIR:-$root/build}
out=$root/bench-out
model=""
repeat=0
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --model) model=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --repeat)
      repeat=$2
      [[ "$repeat" =~ ^[1-9][0-9]*$ ]] || { echo "run_peers: --repeat wants a count >= 1, got '$repeat'" >&2; exit 2; }
      shift 2 ;;
    *) args+=("$1"); shift ;;
  esac
done
mkdir -p "$out"

if [ ! -d "$root/bench/peers/node_modules/onnxruntime-node" ]; then
  echo "run_peers: installing onnxruntime-node (CPU binaries) into bench/peers/node_modules" >&2
  (cd "$root/bench/peers" &&
    ONNXRUNTIME_NODE_INSTALL_CUDA=skip ONNXRUNTIME_NODE_INSTALL=skip npm ci --no-audit --no-fund)
fi

[ -f "$build/build.ninja" ] || cmake --preset release -S "$root" >&2
cmake --build "$build" --target kestrel kestrel_peers -j2 >&2

run() {  # run MODEL OUT_DIR
  mkdir -p "$2"
  echo "run_peers: $1: uptime before: $(uptime)" >&2
  "$build/bin/kestrel_peers" --model "$1" --out "$2" --ort-server "$root/bench/peers/ort_server.js" "${args[@]}"
  echo "run_peers: $1: uptime after: $(uptime)" >&2
}

run_set() {  # run_set OUT_DIR: the --model, or the three standard sizes
  if [ -n "$model" ]; then
    run "$model" "$1"
    return
  fi
  # name, input side, width multiplier
  for size in "full 224 1" "w050_128 128 0.5" "w025_96 96 0.25"; do
    read -r name input width <<< "$size"
    file=$out/googlenet_lstm_$name.kestrel
    [ -f "$file" ] || "$build/bin/kestrel" testmodel --arch googlenet --head lstm --input "$input" --width "$width" \
      --out "$file" >&2
    run "$file" "$1/$name"
  done
}

if [ "$repeat" -eq 0 ]; then
  run_set "$out"
  exit 0
fi
for i in $(seq "$repeat"); do
  echo "run_peers: run $i of $repeat" >&2
  if [ -n "$model" ]; then run_set "$out/run$i/model"; else run_set "$out/run$i"; fi
done
/usr/bin/python3 "$root/bench/peers_summary.py" "$out"
