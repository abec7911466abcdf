#!/usr/bin/env bash
# Seed corpus for the `shell` fuzz target: every small shell file of examples/ and, where it is
# beside the checkout, ../shared/data, each behind the byte that picks its reader (0 OBJ,
# 1 glTF, 2 GLB, 3 CityJSON, 4 CityJSONSeq, 5 CityGML). Files over 2 MB are left out (libFuzzer
# mutates small inputs best). Run from the repository root; writes fuzz/corpus/shell/.
set -euo pipefail
out=fuzz/corpus/shell
mkdir -p "$out"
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
for f in examples/* ../shared/data/*/*; do
  [ -f "$f" ] || continue
  [ "$(stat -c %s "$f")" -le 2000000 ] || continue
  byte=$(pick "$f") || continue
  { printf "\\x0$byte"; cat "$f"; } > "$out/$(basename "$f")"
  n=$((n + 1))
done
echo "$n seeds in $out" >&2
