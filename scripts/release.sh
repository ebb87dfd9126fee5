#!/usr/bin/env bash
# Release archives from the built trees (after scripts/ci/setup.sh and scripts/build-windows.sh):
#   out/release/speechface-<version>-windows-x86_64.zip     (build-windows's install tree)
#   out/release/speechface-<version>-linux-x86_64.tar.gz    (build's install tree)
# each with a .sha256 beside it (`sha256sum -c` checks it). An archive holds one folder: bin/ (the
# program and, on Windows, speechface.dll), lib/ (import libraries, .def, static library, CMake package,
# pkg-config file), include/, share/speechface/ (the built-in models, the viewer's web/), examples/c and
# a README for its platform. Archives are written whole or not at all (made in a temporary folder).
#   bash scripts/release.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
SRC="$PWD"
OUT="$(mkdir -p "${1:-out/release}" && cd "${1:-out/release}" && pwd)"
VERSION="$(sed -n 's/^project(speechface VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)"
[ -n "$VERSION" ] || { echo "release: no version in CMakeLists.txt" >&2; exit 1; }
[ -x build/cli/speechface ] || { echo "release: no Linux build (scripts/ci/setup.sh builds it)" >&2; exit 1; }
[ -f build-windows/speechface.exe ] || { echo "release: no Windows build (run scripts/build-windows.sh)" >&2; exit 1; }
[ -f web/vendor/three.module.js ] || { echo "release: web/vendor is missing (run scripts/web-deps.sh)" >&2; exit 1; }
command -v zip >/dev/null || { echo "release: zip is missing (scripts/ci/setup.sh installs it)" >&2; exit 1; }
cmake --build build --target speechface speechface_shared speechface_static >/dev/null
cmake --build build-windows >/dev/null
T="$(mktemp -d)"; trap 'rm -rf "$T"' EXIT

stage() {  # BUILD_DIR NAME README: the install tree, the C example and the README in $T/NAME
  local dir="$T/$2"
  cmake --install "$1" --prefix "$dir" >/dev/null
  mkdir -p "$dir/examples"
  cp -r examples/c "$dir/examples/"
  rm -rf "$dir/examples/c/build"
  cp "$3" "$dir/$(basename "$3")"
}
checksum() { (cd "$OUT" && sha256sum "$1" >"$1.sha256.tmp" && mv "$1.sha256.tmp" "$1.sha256"); }

win="speechface-$VERSION-windows-x86_64"
stage build-windows "$win" "$SRC/scripts/release/README-windows.txt"
# Windows' line ends for the text a Windows user opens in Notepad.
sed -i 's/$/\r/' "$T/$win/README-windows.txt"
(cd "$T" && zip -qr -9 "$win.zip" "$win")
mv "$T/$win.zip" "$OUT/$win.zip.tmp" && mv "$OUT/$win.zip.tmp" "$OUT/$win.zip"
checksum "$win.zip"

lin="speechface-$VERSION-linux-x86_64"
stage build "$lin" "$SRC/scripts/release/README-linux.txt"
tar -C "$T" -czf "$T/$lin.tar.gz" --owner=0 --group=0 "$lin"
mv "$T/$lin.tar.gz" "$OUT/$lin.tar.gz.tmp" && mv "$OUT/$lin.tar.gz.tmp" "$OUT/$lin.tar.gz"
checksum "$lin.tar.gz"

for f in "$win.zip" "$lin.tar.gz"; do
  echo "release: $OUT/$f $(stat -c %s "$OUT/$f") bytes, sha256 $(cut -d' ' -f1 "$OUT/$f.sha256")"
done
