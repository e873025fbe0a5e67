#!/usr/bin/env bash
# The runtime as another project uses it (docs/integrating.md), run by tools/test.sh:
#  1. runtime/ configured as a project of its own, built, and installed with cmake --install into
#     a fresh prefix (nothing of the trainer is built or needed);
#  2. examples/onboard/cpp and examples/onboard/c built against that prefix with
#     find_package(KestrelRuntime), and run on a model and a raw RGB image;
#  3. nm -u of the installed archive: no allocator, no exception symbols; no installed header
#     includes a generated, FlatBuffers or gemmlowp header;
#  4. the C example built by cc alone with pkg-config (kestrel-runtime.pc), and again with the
#     model compiled in (kestrel testmodel --c-array, the flag kestrel export has too): the same
#     poses as from the file;
#  5. a parent project that add_subdirectory()s the repository (examples/onboard/subproject);
#  6. with --aarch64: steps 1-3 cross-built for AArch64, the examples run under qemu-aarch64.
# MODEL (default: build/bin/kestrel testmodel --arch tiny) is the model the examples run.
#   tools/onboard-examples.sh [--aarch64] [--model MODEL] [--work DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
aarch64=0
model=""
work=""
while [ $# -gt 0 ]; do
  case "$1" in
    --aarch64) aarch64=1 ;;
    --model) model=$2; shift ;;
    --work) work=$2; shift ;;
    *) echo "usage: $0 [--aarch64] [--model MODEL] [--work DIR]" >&2; exit 2 ;;
  esac
  shift
done
if [ -z "$work" ]; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi
mkdir -p "$work/native" "$work/aarch64"
if [ -z "$model" ]; then
  model=$work/model.kestrel
  build/bin/kestrel testmodel --arch tiny --head lstm --input 64 --out "$model" --c-array "$work/model.c"
fi
# A 96x72 raw RGB888 image: a pattern of the bytes 0..255 (any camera frame as raw RGB works).
image=$work/frame.rgb
python3 -c "import sys; sys.stdout.buffer.write(bytes((i * 7) % 256 for i in range(96 * 72 * 3)))" > "$image"

# install_and_run NAME [CMAKE ARGS...]: steps 1-3 for one target; RUN is how a program runs.
install_and_run() {
  local name=$1; shift
  local prefix=$work/$name/prefix
  cmake -S runtime -B "$work/$name/runtime" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@" > "$work/$name/configure.log"
  cmake --build "$work/$name/runtime" -j1
  cmake --install "$work/$name/runtime" --prefix "$prefix"
  cmake -DNM="${NM:-nm}" -DARCHIVE="$prefix/lib/libkestrel_runtime.a" -P tests/runtime/nm_check.cmake
  # The installed headers stand alone (this machine has FlatBuffers in /usr/include, so compiling
  # the examples alone would not show a stray include).
  if grep -rnE '#include [<"](flatbuffers|gemmlowp|fixedpoint|kestrel/schema)' "$prefix/include"; then
    echo "an installed header includes a generated, FlatBuffers or gemmlowp header" >&2
    exit 1
  fi
  for language in cpp c; do
    cmake -S examples/onboard/$language -B "$work/$name/example-$language" -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DKestrelRuntime_DIR="$prefix/lib/cmake/KestrelRuntime" "$@" > "$work/$name/example-$language.log"
    cmake --build "$work/$name/example-$language" -j1
    echo "-- $name $language: synthetic frames"
    $RUN "$work/$name/example-$language/kestrel_example_$language" "$model" 3
    echo "-- $name $language: $image"
    $RUN "$work/$name/example-$language/kestrel_example_$language" "$model" 2 "$image" 96 72
  done
}

RUN="" install_and_run native
echo "-- pkg-config: the C example built by the C compiler alone (the archive needs libc and libm only)"
export PKG_CONFIG_PATH=$work/native/prefix/lib/pkgconfig
echo "kestrel-runtime $(pkg-config --modversion kestrel-runtime): $(pkg-config --cflags --libs kestrel-runtime)"
# shellcheck disable=SC2046
cc -std=c99 -Wall -Wextra -Werror -O2 examples/onboard/c/main.c $(pkg-config --cflags --libs kestrel-runtime) \
  -o "$work/native/kestrel_example_c_pkgconfig"
"$work/native/kestrel_example_c_pkgconfig" "$model" 1
if [ -f "$work/model.c" ]; then
  echo "-- the model compiled in as a C array (kestrel testmodel --c-array): the poses of the model file"
  # shellcheck disable=SC2046
  cc -std=c99 -Wall -Wextra -Werror -O2 -DKESTREL_EXAMPLE_EMBEDDED_MODEL examples/onboard/c/main.c "$work/model.c" \
    $(pkg-config --cflags --libs kestrel-runtime) -o "$work/native/kestrel_example_c_embedded"
  "$work/native/kestrel_example_c_pkgconfig" "$model" 3 | tail -n +2 > "$work/native/poses_file.txt"
  "$work/native/kestrel_example_c_embedded" "$model" 3 | tail -n +2 > "$work/native/poses_embedded.txt"
  diff "$work/native/poses_file.txt" "$work/native/poses_embedded.txt"
  cat "$work/native/poses_embedded.txt"
else
  echo "-- (--model given: no C array of it, the embedded-model build is skipped)"
fi

echo "-- parent project with add_subdirectory (examples/onboard/subproject)"
cmake -S examples/onboard/subproject -B "$work/subproject" -G Ninja -DCMAKE_BUILD_TYPE=Release > "$work/subproject.log"
cmake --build "$work/subproject" -j1
"$work/subproject/kestrel_example_subproject" "$model" 1

if [ $aarch64 = 1 ]; then
  RUN="qemu-aarch64 -L /usr/aarch64-linux-gnu -cpu max" NM=aarch64-linux-gnu-nm \
    install_and_run aarch64 "-DCMAKE_TOOLCHAIN_FILE=$repo/cmake/toolchains/aarch64-linux-gnu.cmake"
fi
echo "-- onboard examples: all ran"
