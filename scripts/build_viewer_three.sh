#!/usr/bin/env bash
# Rebuild the vendored three.js bundle of the viewer (src/sort3d/viewer/static/three.bundle.min.js)
# from the npm packages `three` and `esbuild`, in a temporary directory. Needs node + npm and the npm
# registry; the package itself never needs them (the built file is committed with its licence).
#   scripts/build_viewer_three.sh [THREE_VERSION]
set -euo pipefail
ver="${1:-0.187.0}"
root="$(cd "$(dirname "$0")/.." && pwd)"
out="$root/src/sort3d/viewer/static"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
cd "$tmp"
npm install --no-save --no-audit --no-fund "three@$ver" esbuild@0.28 >/dev/null
cp "$root/scripts/viewer_three_entry.js" entry.js
./node_modules/.bin/esbuild entry.js --bundle --minify --format=iife --global-name=THREE \
  --legal-comments=none --target=es2020 \
  --banner:js="/* three.js $ver (MIT licence: LICENSE-three.txt) + OrbitControls; built by scripts/build_viewer_three.sh */" --outfile="$out/three.bundle.min.js"
cp node_modules/three/LICENSE "$out/LICENSE-three.txt"
echo "three.js $ver + OrbitControls -> $out/three.bundle.min.js ($(wc -c <"$out/three.bundle.min.js") bytes)"
