#!/usr/bin/env bash
# Render the reference images for tests/golden/list.txt with the original
# Sunflow (../shared/tools/sunflow-ref) as PNG (its HDR writer emits spurious
# white pixels), downscale them 4x in linear light and store them as
# tests/golden/NAME.exr. Existing goldens are kept unless FORCE=1.
# Usage: tests/golden/make.sh [NAME...]   (run from the repo root)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
ref="${SUNFLOW_REF:-$root/../shared/tools/sunflow-ref/sunflow-ref}"
threads=${THREADS:-2}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo build --release --example golden >&2
golden="${CARGO_TARGET_DIR:-$root/target}/release/examples/golden"
grep -v '^\s*#' "$root/tests/golden/list.txt" | while read -r name scene res; do
  [ -z "$name" ] && continue
  if [ $# -gt 0 ] && [[ ! " $* " =~ " $name " ]]; then continue; fi
  out="$root/tests/golden/$name.exr"
  # REF_DIR: reuse reference PNGs rendered earlier (same NAME, same size).
  if [ -n "${REF_DIR:-}" ] && [ -f "$REF_DIR/$name.png" ]; then
    "$golden" downscale "$REF_DIR/$name.png" "$out" 4; continue
  fi
  if [ -f "$out" ] && [ "${FORCE:-0}" != 1 ]; then continue; fi
  echo "== $name ($scene at $res)" >&2
  # Run in the scene's folder: Sunflow opens particle files relative to the CWD.
  (cd "$(dirname "$root/$scene")" && "$ref" "$root/$scene" "$tmp/$name.png" "$threads" "$res") > "$tmp/$name.log" 2>&1 || {
    tail -20 "$tmp/$name.log" >&2; exit 1; }
  grep render_seconds "$tmp/$name.log" >&2 || true
  "$golden" downscale "$tmp/$name.png" "$out" 4
done
