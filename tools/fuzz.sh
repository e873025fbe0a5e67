#!/usr/bin/env bash
# Runs the libFuzzer targets (tests/fuzz/, docs/reliability.md) for a given time or a given
# number of executions each and prints what they did: executions, wall time, coverage at the
# start (the corpus loaded) and at the end (libFuzzer's cov = edges, ft = features), corpus size,
# crashes and the machine's load average while it ran.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET | -runs=N] [TARGET...]     (default 60 seconds, all targets)
#   tools/fuzz.sh --merge [TARGET...]
#
# Targets: model preprocess frame_stream seven_scenes_pose seven_scenes_split cambridge_labels
# pose_list camera_intrinsics. `-runs=N` stops each target after N executions instead of a time.
#
# Builds the `fuzz` preset (clang 14, ASan + UBSan, build-fuzz/) when needed. Each target starts
# from the committed seeds (tests/fuzz/corpus/TARGET) plus what earlier runs found
# (build-fuzz/fuzz-corpus/TARGET, never committed by this script); a crash, leak or sanitizer
# report leaves its input in build-fuzz/fuzz-artifacts/TARGET/ and makes the script exit 1.
# For a run from the seeds alone (the "cov at start" of the committed corpus), remove
# build-fuzz/fuzz-corpus/TARGET first.
#
# --merge minimises what the runs found: build-fuzz/fuzz-merged/TARGET/ gets the committed seeds
# plus, from build-fuzz/fuzz-corpus/TARGET, only the inputs that reach edges the seeds do not
# (libFuzzer -merge=1 -use_counters=0), and the script lists those new inputs: copy them into
# tests/fuzz/corpus/TARGET/ to commit them.
#
# Environment: FUZZ_JOBS (parallel fuzzing processes per target, default 1), FUZZ_ARGS (more
# libFuzzer flags). Prefix the command with `nice -n 10` on a shared machine.
set -euo pipefail

cd "$(dirname "$0")/.."
root="$(pwd)"
all_targets=(model preprocess frame_stream seven_scenes_pose seven_scenes_split cambridge_labels pose_list
  camera_intrinsics)
build=build-fuzz

merge=0
limit=(-max_total_time=60)
case "${1:-}" in
  --merge)
    merge=1
    shift
    ;;
  -runs=*)
    [[ "$1" =~ ^-runs=[0-9]+$ ]] || { echo "fuzz.sh: $1: expected -runs=N" >&2; exit 2; }
    limit=("$1")
    shift
    ;;
  '' | *[!0-9]*) ;;
  *)
    limit=(-max_total_time="$1")
    shift
    ;;
esac
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
for target in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $target "* ]] || { echo "fuzz.sh: unknown target '$target'" >&2; exit 2; }
done
jobs="${FUZZ_JOBS:-1}"

if [ ! -f "$build/CMakeCache.txt" ]; then cmake --preset fuzz >/dev/null; fi
cmake --build "$build" --target "${targets[@]/#/fuzz_}" -j2

if [ "$merge" -eq 1 ]; then
  for target in "${targets[@]}"; do
    seeds="$root/tests/fuzz/corpus/$target"
    merged="$root/$build/fuzz-merged/$target"
    rm -rf "$merged"
    mkdir -p "$merged" "$root/$build/fuzz-corpus/$target" "$root/$build/fuzz-logs"
    cp "$seeds"/* "$merged/"
    # -merge=1 keeps what is in the first folder and adds, from the others, only inputs with
    # coverage the first one lacks; -use_counters=0 counts edges only, not hit counts, which
    # keeps the committed corpus to tens of KB (a run's own corpus keeps the rest).
    "$root/$build/bin/fuzz_$target" -merge=1 -use_counters=0 ${FUZZ_ARGS:-} "$merged" \
      "$root/$build/fuzz-corpus/$target" >"$root/$build/fuzz-logs/$target.merge.log" 2>&1
    echo "$target: inputs that add coverage to the seeds (in $merged):"
    for file in "$merged"/*; do
      [ -e "$seeds/$(basename "$file")" ] || printf '  %s (%d bytes)\n' "$(basename "$file")" "$(stat -c %s "$file")"
    done
  done
  exit 0
fi

failed=0
printf '%-19s %7s %10s %7s %13s %13s %7s %7s %s\n' target seconds executions exec/s 'cov start/end' \
  'ft start/end' corpus crashes 'load avg (min-max)'
for target in "${targets[@]}"; do
  corpus="$build/fuzz-corpus/$target"
  artifacts="$build/fuzz-artifacts/$target"
  log="$build/fuzz-logs/$target.log"
  loads="$build/fuzz-logs/$target.load"
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  rm -rf "$log" "$loads" "$build/fuzz-logs/$target.jobs"
  start=$(date +%s)
  status=0
  # The 1-minute load average every 10 s while the target runs (other work on the machine slows
  # it down: the rates are only comparable at similar loads).
  (while true; do
    cut -d' ' -f1 /proc/loadavg >>"$loads"
    sleep 10
  done) &
  sampler=$!
  # -print_final_stats gives the execution count. With FUZZ_JOBS > 1, separate processes share
  # the corpus; each writes fuzz-N.log in the working directory (the job folder), and the
  # parent's output repeats each job's log when it ends.
  parallel=()
  [ "$jobs" -gt 1 ] && parallel=(-jobs="$jobs" -workers="$jobs")
  job_dir="$root/$build/fuzz-logs/$target.jobs"
  mkdir -p "$job_dir"
  (cd "$job_dir" && "$root/$build/bin/fuzz_$target" "$root/$corpus" "$root/tests/fuzz/corpus/$target" \
    "${limit[@]}" -print_final_stats=1 -artifact_prefix="$root/$artifacts/" "${parallel[@]}" \
    ${FUZZ_ARGS:-}) >"$log" 2>&1 || status=$?
  kill "$sampler" 2>/dev/null || true
  wait "$sampler" 2>/dev/null || true
  elapsed=$(($(date +%s) - start))
  executions=$(awk '/stat::number_of_executed_units:/ {sum += $2} END {print sum + 0}' "$log")
  inited=$(grep -oE 'INITED cov: [0-9]+ ft: [0-9]+' "$log" | head -n 1 || true)
  coverage=$(grep -oE 'cov: [0-9]+ ft: [0-9]+' "$log" | tail -n 1 || true)
  load=$(sort -n "$loads" 2>/dev/null | sed -n '1p;$p' | paste -sd- -)
  crashes=$(find "$artifacts" -type f | wc -l)
  printf '%-19s %7d %10d %7d %13s %13s %7d %7d %s\n' "$target" "$elapsed" "$executions" \
    $((executions / (elapsed > 0 ? elapsed : 1))) \
    "$(awk '{print $3}' <<<"$inited")/$(awk '{print $2}' <<<"$coverage")" \
    "$(awk '{print $5}' <<<"$inited")/$(awk '{print $4}' <<<"$coverage")" \
    "$(find "$corpus" -type f | wc -l)" "$crashes" "${load:-?}"
  if [ "$status" -ne 0 ] || [ "$crashes" -gt 0 ]; then
    failed=1
    echo "fuzz_$target: exit status $status, $crashes input(s) in $artifacts/ (log: $log)" >&2
    grep -E 'ERROR|FUZZ_CHECK|runtime error|SUMMARY|terminate' "$log" | head -n 20 >&2 || true
  fi
done
exit "$failed"
