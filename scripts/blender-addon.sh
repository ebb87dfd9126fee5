#!/usr/bin/env bash
# The Blender add-on's zip: blender/speechface_bake/ with the Python package (python/speechface) and
# the engine's library (build/libspeechface.so.0) inside it, for Edit > Preferences > Add-ons >
# Install (Blender 3.4+) or, from 4.2, Install from Disk (blender_manifest.toml).
#   bash scripts/blender-addon.sh [OUT_DIR]      -> OUT_DIR/speechface_bake-<version>.zip (default out/blender)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="$(mkdir -p "${1:-out/blender}" && cd "${1:-out/blender}" && pwd)"
LIB="${SPEECHFACE_LIBRARY:-build/libspeechface.so.0}"
[ -f "$LIB" ] || { echo "blender-addon: no engine library at $LIB (scripts/ci/setup.sh builds it)" >&2; exit 1; }
VERSION="$(sed -n 's/^version = "\(.*\)"/\1/p' blender/speechface_bake/blender_manifest.toml)"
T="$(mktemp -d)"; trap 'rm -rf "$T"' EXIT
mkdir -p "$T/speechface_bake/speechface/_lib"
cp blender/speechface_bake/__init__.py blender/speechface_bake/blender_manifest.toml "$T/speechface_bake/"
cp python/speechface/*.py python/speechface/py.typed "$T/speechface_bake/speechface/"
cp "$(realpath "$LIB")" "$T/speechface_bake/speechface/_lib/libspeechface.so.0"
(cd "$T" && zip -qr -9 "addon.zip" speechface_bake)
mv "$T/addon.zip" "$OUT/speechface_bake-$VERSION.zip"
echo "blender-addon: $OUT/speechface_bake-$VERSION.zip $(stat -c %s "$OUT/speechface_bake-$VERSION.zip") bytes"
