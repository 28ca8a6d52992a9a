#!/usr/bin/env bash
# Reference images for tests/golden/gi_list.txt, made like make.sh does for
# list.txt: Sunflow's PNG (../shared/tools/sunflow-ref), 4x box-downscaled in
# linear light, stored as tests/golden/NAME.exr. Existing goldens are kept
# unless FORCE=1. REF_DIR keeps/reuses the full-size PNGs.
# Usage: tests/golden/make_gi.sh [NAME...]   (run from the repo root)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
ref="${SUNFLOW_REF:-$root/../shared/tools/sunflow-ref/sunflow-ref}"
threads=${THREADS:-2}
refs=${REF_DIR:-$(mktemp -d)}
mkdir -p "$refs"
cargo build --release --example golden >&2
golden="${CARGO_TARGET_DIR:-$root/target}/release/examples/golden"
grep -v '^\s*#' "$root/tests/golden/gi_list.txt" | while read -r name scene res; do
  [ -z "$name" ] && continue
  if [ $# -gt 0 ] && [[ ! " $* " =~ " $name " ]]; then continue; fi
  out="$root/tests/golden/$name.exr"
  if [ -f "$out" ] && [ "${FORCE:-0}" != 1 ]; then continue; fi
  if [ ! -f "$refs/$name.png" ]; then
    echo "== $name ($scene at $res)" >&2
    "$ref" "$root/$scene" "$refs/$name.png" "$threads" "$res" > "$refs/$name.log" 2>&1 || {
      tail -20 "$refs/$name.log" >&2; exit 1; }
    grep render_seconds "$refs/$name.log" >&2 || true
  fi
  "$golden" downscale "$refs/$name.png" "$out" 4
done
