#!/usr/bin/env bash
# The README's test command: installs what is missing, builds everything and runs every test:
#   build/              the whole project, optimised, with all GoogleTest suites (ctest)
#   build-asan/         the runtime and its tests again under AddressSanitizer + UndefinedBehaviorSanitizer
#   build-tsan/         two sessions on one model in two threads under ThreadSanitizer
#   build-aarch64/      the runtime, its tests and firmware-sim cross-built for AArch64 and run under
#                       qemu-aarch64 (the golden fixture replays there bit for bit on every NEON table)
#   build-cortex-m7/    the runtime library for bare-metal Cortex-M7 (arm-none-eabi-gcc); its code size
#   (a temporary dir)   the runtime installed into a fresh prefix and examples/onboard built against it
#                       with find_package, run natively and under qemu-aarch64 (tools/onboard-examples.sh)
# Each stage's wall time is printed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup-debian.sh

timings=()
stage_start=0
step() {
  printf '\n== %s\n' "$*"
  stage_name="$*"
  stage_start=$SECONDS
}
done_step() { timings+=("$(printf '%6d s  %s' $((SECONDS - stage_start)) "$stage_name")"); }

step "release build (build/)"
cmake --preset release
cmake --build --preset release
done_step
step "ONNX Runtime for the peer cross-check tests (bench/peers/node_modules, npm registry)"
if [ ! -d bench/peers/node_modules/onnxruntime-node ]; then
  (cd bench/peers && ONNXRUNTIME_NODE_INSTALL_CUDA=skip ONNXRUNTIME_NODE_INSTALL=skip npm ci --no-audit --no-fund)
fi
done_step
step "node-mavlink for the MAVLink round-trip test (tests/mavlink/node_modules, npm registry)"
if [ ! -d tests/mavlink/node_modules/node-mavlink ]; then
  (cd tests/mavlink && npm ci --no-audit --no-fund)
fi
done_step
step "tests (build/)"
ctest --preset release
done_step

step "runtime under ASan + UBSan (build-asan/)"
cmake --preset asan
cmake --build --preset asan
done_step
step "tests under ASan + UBSan (build-asan/)"
ctest --preset asan
done_step

step "the thread-safety test under ThreadSanitizer (build-tsan/)"
cmake --preset tsan
cmake --build --preset tsan
ctest --preset tsan
done_step

step "AArch64 cross build (build-aarch64/)"
cmake --preset aarch64
cmake --build --preset aarch64
done_step
step "tests under qemu-aarch64 (build-aarch64/)"
ctest --preset aarch64
done_step

step "onboard examples: cmake --install into a fresh prefix, find_package, C and C++, x86-64 and AArch64 (qemu)"
tools/onboard-examples.sh --aarch64
done_step

step "Cortex-M7 runtime library (build-cortex-m7/)"
cmake --preset cortex-m7
cmake --build --preset cortex-m7
echo "Cortex-M7 code size of libkestrel_runtime.a (MinSizeRel, Thumb-2, before linking):"
arm-none-eabi-size -t build-cortex-m7/runtime/libkestrel_runtime.a
done_step

printf '\n== stage times\n'
printf '%s\n' "${timings[@]}"
step "all tests passed"
