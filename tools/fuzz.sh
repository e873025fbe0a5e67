#!/usr/bin/env bash
# Runs the libFuzzer targets (tests/fuzz/, docs/reliability.md) for a given time each and prints
# what they did: executions, coverage (libFuzzer's cov = edges, ft = features), corpus size and
# crashes.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET (default 60)] [TARGET...]   (targets: model preprocess)
#
# Builds the `fuzz` preset (clang 14, ASan + UBSan, build-fuzz/) when needed. Each target starts
# from the committed seeds (tests/fuzz/corpus/TARGET) plus what earlier runs found
# (build-fuzz/fuzz-corpus/TARGET, never committed by this script); a crash, leak or sanitizer
# report leaves its input in build-fuzz/fuzz-artifacts/TARGET/ and makes the script exit 1.
# Environment: FUZZ_JOBS (parallel fuzzing processes per target, default 1), FUZZ_ARGS (more
# libFuzzer flags).
set -euo pipefail

cd "$(dirname "$0")/.."
root="$(pwd)"
seconds="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(model preprocess)
jobs="${FUZZ_JOBS:-1}"
build=build-fuzz

if [ ! -f "$build/CMakeCache.txt" ]; then cmake --preset fuzz >/dev/null; fi
cmake --build "$build" --target "${targets[@]/#/fuzz_}" -j2

failed=0
printf '%-11s %9s %12s %10s %7s %7s %7s %s\n' target seconds executions exec/s cov ft corpus crashes
for target in "${targets[@]}"; do
  corpus="$build/fuzz-corpus/$target"
  artifacts="$build/fuzz-artifacts/$target"
  log="$build/fuzz-logs/$target.log"
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  rm -rf "$log" "$build/fuzz-logs/$target.jobs"
  start=$(date +%s)
  status=0
  # -print_final_stats gives the execution count. With FUZZ_JOBS > 1, separate processes share
  # the corpus; each writes fuzz-N.log in the working directory (the job folder), and the
  # parent's output repeats each job's log when it ends.
  parallel=()
  [ "$jobs" -gt 1 ] && parallel=(-jobs="$jobs" -workers="$jobs")
  job_dir="$root/$build/fuzz-logs/$target.jobs"
  mkdir -p "$job_dir"
  (cd "$job_dir" && "$root/$build/bin/fuzz_$target" "$root/$corpus" "$root/tests/fuzz/corpus/$target" \
    -max_total_time="$seconds" -print_final_stats=1 -artifact_prefix="$root/$artifacts/" "${parallel[@]}" \
    ${FUZZ_ARGS:-}) >"$log" 2>&1 || status=$?
  elapsed=$(($(date +%s) - start))
  executions=$(awk '/stat::number_of_executed_units:/ {sum += $2} END {print sum + 0}' "$log")
  coverage=$(grep -oE 'cov: [0-9]+ ft: [0-9]+' "$log" | tail -n 1 || true)
  cov=$(awk '{print $2}' <<<"$coverage")
  ft=$(awk '{print $4}' <<<"$coverage")
  crashes=$(find "$artifacts" -type f | wc -l)
  printf '%-11s %9d %12d %10d %7s %7s %7d %d\n' "$target" "$elapsed" "$executions" \
    $((executions / (elapsed > 0 ? elapsed : 1))) "${cov:-?}" "${ft:-?}" "$(find "$corpus" -type f | wc -l)" "$crashes"
  if [ "$status" -ne 0 ] || [ "$crashes" -gt 0 ]; then
    failed=1
    echo "fuzz_$target: exit status $status, $crashes input(s) in $artifacts/ (log: $log)" >&2
    grep -E 'ERROR|FUZZ_CHECK|runtime error|SUMMARY' "$log" | head -n 20 >&2 || true
  fi
done
exit "$failed"
