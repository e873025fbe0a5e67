#!/usr/bin/env bash
# Instructions per frame of the AArch64 kernel tables, counted under qemu-aarch64 (no AArch64
# machine here to time them on; docs/benchmark.md, "AArch64"):
#
#   bench/aarch64_insn_count.sh --stream S.kstream MODEL... [--tables reference,neon,neon_dot]
#                               [--fw-sim FW_SIM (default: build-aarch64/bin/kestrel-fw-sim)]
#
# For each model and table it runs the AArch64 kestrel-fw-sim (cmake --preset aarch64 && cmake
# --build --preset aarch64) on 1 and on 3 frames of the stream with the carried-state head, so
# that every frame does the same work, logs qemu's translation blocks and their runs
# (-d in_asm,exec,nochain) into bench/qemu_insn_count.py, and prints (count(3) - count(1)) / 2:
# the guest instructions of one frame's Session::Push (preprocessing included), the load,
# planning and first frame cancelling out. A count says how much work each table does, not how
# long it takes on a core: it weighs a multiply-accumulate like a load and sees no cache.
set -euo pipefail
here=$(dirname "$0")

usage() {
  sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}
stream=""
fwsim=$here/../build-aarch64/bin/kestrel-fw-sim
tables=reference,neon,neon_dot
models=()
while [ $# -gt 0 ]; do
  case "$1" in
    --stream) stream=$2; shift 2 ;;
    --fw-sim) fwsim=$2; shift 2 ;;
    --tables) tables=$2; shift 2 ;;
    -h|--help) usage ;;
    -*) echo "aarch64_insn_count: unknown flag $1" >&2; usage ;;
    *) models+=("$1"); shift ;;
  esac
done
[ -n "$stream" ] && [ ${#models[@]} -gt 0 ] || usage
[ -x "$fwsim" ] || { echo "aarch64_insn_count: $fwsim is not an executable (cmake --preset aarch64 && cmake --build --preset aarch64)" >&2; exit 2; }
command -v qemu-aarch64 > /dev/null || { echo "aarch64_insn_count: qemu-aarch64 not found (Debian's qemu-user)" >&2; exit 2; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Guest instructions of a whole fw-sim run over the first $3 frames with table $2 on model $1.
count() {
  local log="$work/log" out="$work/count"
  rm -f "$log" && mkfifo "$log"
  python3 "$here/qemu_insn_count.py" < "$log" > "$out" &
  local reader=$!
  qemu-aarch64 -L /usr/aarch64-linux-gnu -cpu max -d in_asm,exec,nochain -D "$log" \
    "$fwsim" --model "$1" --stream "$stream" --kernels "$2" --mode carried --max-frames "$3" > /dev/null ||
    { echo "aarch64_insn_count: kestrel-fw-sim failed on $1 with $2" >&2; exit 1; }
  wait "$reader"
  cut -d' ' -f1 "$out"
}

printf '| model | table | instructions per frame | vs reference |\n|---|---|---:|---:|\n'
for model in "${models[@]}"; do
  reference=""
  for table in ${tables//,/ }; do
    printf 'aarch64_insn_count: %s, %s\n' "$(basename "$model")" "$table" >&2
    one=$(count "$model" "$table" 1)
    three=$(count "$model" "$table" 3)
    per_frame=$(( (three - one) / 2 ))
    [ "$table" = reference ] && reference=$per_frame
    ratio=""
    [ -n "$reference" ] && ratio=$(python3 -c "print(f'{$per_frame / $reference:.3f} x')")
    printf '| %s | %s | %s | %s |\n' "$(basename "$model")" "$table" "$per_frame" "$ratio"
  done
done
