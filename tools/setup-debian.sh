#!/usr/bin/env bash
# Installs every Debian 12 package Kestrel needs to build, test and run its demo.
# Safe to run again: apt-get skips what is already there. Runs apt through sudo when not root.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config ccache clang libclang-rt-14-dev
  # runtime dependencies (header-only for the onboard library)
  libflatbuffers-dev flatbuffers-compiler libgemmlowp-dev
  # host side: trainer, tools, tests
  libtorch-dev libopenblas0-pthread libopencv-dev libjpeg-dev libeigen3-dev
  libcli11-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
  libgloo-dev libonnx-dev libprotobuf-dev
  # the benchmark's ONNX Runtime peer runs in node (bench/run_peers.sh installs onnxruntime-node with npm)
  nodejs
  # fixtures and the PyTorch comparison run in Debian's python
  python3 python3-torch python3-torchvision python3-onnx python3-numpy
  # other targets: aarch64 under qemu-user, Cortex-M7 bare metal
  g++-aarch64-linux-gnu qemu-user gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} Debian packages are installed"
  exit 0
fi

sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
echo "setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
"${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update
"${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
