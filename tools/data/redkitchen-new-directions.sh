#!/usr/bin/env bash
# Makes the redkitchen split whose test frames look in directions training never looked
# (../shared/data/README.md): seq-01 frames 75-174 are the test set; training takes every other
# frame of the 600 except 15 on either side of the test block (seq-01 0-59 and 190-449, all of
# seq-02). The folder is a 7-Scenes layout of symbolic links to the shared frames (images, poses,
# depth; nothing is copied), so every command reads it with the 7-Scenes loader:
#   seq-01 = seq-01 frames 0-59       (train)
#   seq-02 = seq-01 frames 190-449    (train)
#   seq-03 = seq-02 frames 0-149      (train)
#   seq-04 = seq-01 frames 75-174     (test)
# Usage: tools/data/redkitchen-new-directions.sh OUT [SHARED_REDKITCHEN]
set -euo pipefail

out=${1:?usage: $0 OUT [path to ../shared/data/7scenes-redkitchen]}
src=$(realpath "${2:-$(dirname "$0")/../../../shared/data/7scenes-redkitchen}")
[ -d "$src/seq-01" ] && [ -d "$src/seq-02" ] || { echo "$0: $src is not the shared 7scenes-redkitchen folder" >&2; exit 1; }

# link SEQUENCE_OUT SEQUENCE_IN FIRST LAST: frames FIRST..LAST keep their names and numbers.
link() {
  local dir="$out/$1"
  mkdir -p "$dir"
  for ((n = $3; n <= $4; n++)); do
    local stem
    stem=$(printf 'frame-%06d' "$n")
    for file in "$src/$2/$stem".*; do
      [ -e "$file" ] || { echo "$0: no frame $stem in $src/$2" >&2; exit 1; }
      ln -sfn "$file" "$dir/$(basename "$file")"
    done
  done
}

rm -rf "$out"
mkdir -p "$out"
link seq-01 seq-01 0 59
link seq-02 seq-01 190 449
link seq-03 seq-02 0 149
link seq-04 seq-01 75 174
ln -sfn "$src/camera-intrinsics.txt" "$out/camera-intrinsics.txt"
printf 'sequence1\nsequence2\nsequence3\n' > "$out/TrainSplit.txt"
printf 'sequence4\n' > "$out/TestSplit.txt"
echo "$out: 470 training frames (seq-01..03), 100 test frames (seq-04) linked from $src"
