#!/usr/bin/env bash
# The Blender add-on's test (tests/blender/test_bake.py) in Debian's Blender, headless, with a user
# folder of its own (the add-on is installed there from its zip, as a user installs it).
#   tests/blender/run.sh BUILD_DIR SOURCE_DIR DATA_DIR [OUT_DIR]
set -euo pipefail
BUILD="$(cd "$1" && pwd)"; SRC="$(cd "$2" && pwd)"; DATA="$(cd "$3" && pwd)"
T="$(mktemp -d /tmp/speechface-blender.XXXXXX)"; trap 'rm -rf "$T"' EXIT
OUT="${4:-$T/out}"; mkdir -p "$OUT"
command -v blender >/dev/null || { echo "blender: Debian's blender is missing (scripts/ci/setup.sh installs it)" >&2; exit 1; }
SPEECHFACE_LIBRARY="$BUILD/libspeechface.so.0" bash "$SRC/scripts/blender-addon.sh" "$T/zip"
export BLENDER_USER_SCRIPTS="$T/user/scripts" BLENDER_USER_CONFIG="$T/user/config" HOME="$T/home"
mkdir -p "$BLENDER_USER_SCRIPTS" "$BLENDER_USER_CONFIG" "$HOME"
rc=0
blender -b --factory-startup --python-exit-code 1 --python "$SRC/tests/blender/test_bake.py" -- \
  "$(ls "$T"/zip/speechface_bake-*.zip)" "$DATA/stem-e2va/audio/CXYFNE11.wav" "$OUT" >"$T/blender.log" 2>&1 || rc=$?
grep -v -e "^Read prefs" -e "^Blender quit" -e "^$" -e "^Warning: Nonstandard" -e "^ALSA lib" -e "^AL lib" "$T/blender.log" || true
[ "$rc" = 0 ] || echo "blender: exit $rc" >&2
exit "$rc"
