#!/usr/bin/env bash
# A/B of two kestrel_kernel_bench binaries (docs/benchmark.md, "Comparing two builds"): runs them
# alternately, the order swapped every round, and prints per layer kind the median over the
# rounds of each round's time ratio B / A, with its quartiles. Kinds the change does not touch
# are the control: they should read 1.00; on a noisy host separate batches of either binary
# differ by more than the change being measured, adjacent runs much less.
#
#   bench/ab_kernels.sh A B [--rounds 20] [--threads 1] [--table avx512_vnni] [kernel bench flags ...]
#
# A and B are kestrel_kernel_bench executables (copy build/bin/kestrel_kernel_bench aside before
# rebuilding); the remaining flags go to both (default --reps 5).
set -euo pipefail

usage() {
  sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}
[ $# -ge 2 ] || usage
a=$1
b=$2
shift 2
for binary in "$a" "$b"; do
  [ -x "$binary" ] || { echo "ab_kernels: $binary is not an executable" >&2; exit 2; }
done
rounds=20
threads=1
table=avx512_vnni
flags=()
while [ $# -gt 0 ]; do
  case "$1" in
    --rounds) rounds=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --table) table=$2; shift 2 ;;
    -h|--help) usage ;;
    *) flags+=("$1"); shift ;;
  esac
done
[ ${#flags[@]} -gt 0 ] || flags=(--reps 5)

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) -eq 0 ]; then order="a b"; else order="b a"; fi
  for which in $order; do
    binary=$a
    [ "$which" = b ] && binary=$b
    "$binary" --threads "$threads" --json "${flags[@]}" 2>/dev/null > "$out/$which.$r.json"
  done
  printf '\rab_kernels: round %d/%d' "$r" "$rounds" >&2
done
echo >&2

python3 - "$out" "$rounds" "$table x$threads" "$a" "$b" <<'PY'
import json, statistics, sys
out, rounds, key, a, b = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
ratios = {}
for r in range(1, rounds + 1):
    runs = [json.load(open(f"{out}/{w}.{r}.json")) for w in ("a", "b")]
    if key not in runs[0]["total_ms"]:
        sys.exit(f"ab_kernels: no '{key}' column in the kernel bench's output (see --table, --threads)")
    times = [{k["kind"]: k["ms"][key] for k in run["kinds"]} for run in runs]
    for kind in times[0]:
        ratios.setdefault(kind, []).append(times[1][kind] / times[0][kind])
    ratios.setdefault("all layers", []).append(runs[1]["total_ms"][key] / runs[0]["total_ms"][key])
print(f"B / A, {key}, {rounds} alternated rounds (A = {a}, B = {b})")
print("| kind | median B / A | quartiles |")
print("|---|---:|---|")
for kind, values in ratios.items():
    q = statistics.quantiles(values, n=4) if len(values) > 1 else [values[0]] * 3
    print(f"| {kind} | {statistics.median(values):.3f} | {q[0]:.3f} .. {q[2]:.3f} |")
PY
