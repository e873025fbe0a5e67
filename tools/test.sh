#!/usr/bin/env bash
# The README's test command: installs what is missing, builds everything and runs every test:
#   build/       the whole project, optimised, with all GoogleTest suites (ctest)
#   build-asan/  the runtime and its tests again under AddressSanitizer + UndefinedBehaviorSanitizer
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup-debian.sh

step() { printf '\n== %s\n' "$*"; }
step "release build (build/)"
cmake --preset release
cmake --build --preset release
step "tests (build/)"
ctest --preset release

step "runtime under ASan + UBSan (build-asan/)"
cmake --preset asan
cmake --build --preset asan
ctest --preset asan
step "all tests passed"
