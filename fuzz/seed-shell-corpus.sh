#!/usr/bin/env bash
# Seed corpora for the `shell` fuzz target: every small shell file of examples/ and, where it is
# beside the checkout, ../shared/data. fuzz/corpus/shell/ has each behind the byte that picks its
# reader (0 OBJ, 1 glTF, 2 GLB, 3 CityJSON, 4 CityJSONSeq, 5 CityGML); fuzz/corpus/shell-READER/
# has the files of one reader as they are, for runs with PROXYBUILD_FUZZ_READER=READER. Files
# over 2 MB are left out (libFuzzer mutates small inputs best). Run from the repository root.
set -euo pipefail
out=fuzz/corpus/shell
readers=(obj gltf glb cityjson cityjsonseq citygml)
mkdir -p "$out"
for r in "${readers[@]}"; do mkdir -p "fuzz/corpus/shell-$r"; done
pick() {
  case "$1" in
    *.obj) echo 0 ;;
    *.gltf) echo 1 ;;
    *.glb) echo 2 ;;
    *.city.json) echo 3 ;;
    *.city.jsonl | *.jsonl) echo 4 ;;
    *.gml) echo 5 ;;
    *) return 1 ;;
  esac
}
n=0
seeds=$(mktemp -d)
python3 fuzz/seed-gltf.py "$seeds" "$seeds"
for f in examples/* ../shared/data/*/* "$seeds"/*; do
  [ -f "$f" ] || continue
  [ "$(stat -c %s "$f")" -le 2000000 ] || continue
  byte=$(pick "$f") || continue
  { printf "\\x0$byte"; cat "$f"; } > "$out/$(basename "$f")"
  cp "$f" "fuzz/corpus/shell-${readers[$byte]}/$(basename "$f")"
  n=$((n + 1))
done
rm -r "$seeds"
echo "$n seeds in $out and fuzz/corpus/shell-{$(IFS=,; echo "${readers[*]}")}" >&2
