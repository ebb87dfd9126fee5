#!/usr/bin/env bash
# Builds the core as WebAssembly (build-wasm/wasm/speechface.wasm) with Debian's emscripten, and
# lays out the JS package in js/dist/: speechface.wasm beside the built-in model. The native build
# is untouched. zlib and speexdsp are compiled from Debian's source packages (a deb-src entry and
# apt-get source, into build-wasm/deps; emscripten's own "ports" would download from the internet).
#   bash scripts/build-wasm.sh        (after scripts/ci/setup.sh, which installs emscripten)
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"

for p in emscripten node-acorn dpkg-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
    { echo "build-wasm: $p is missing: run scripts/ci/setup.sh" >&2; exit 1; }
done
# emcc's JS optimizer imports acorn, which Debian installs for Node under /usr/share/nodejs.
export NODE_PATH=/usr/share/nodejs${NODE_PATH:+:$NODE_PATH}

DEPS=build-wasm/deps
mkdir -p "$DEPS"
if ! compgen -G "$DEPS/zlib-*/inflate.c" >/dev/null || ! compgen -G "$DEPS/speexdsp-*/libspeexdsp/resample.c" >/dev/null; then
  SRC_LIST=/etc/apt/sources.list.d/speechface-deb-src.sources
  if ! grep -rqs "^Types:.*deb-src\|^deb-src" /etc/apt/sources.list /etc/apt/sources.list.d/; then
    echo "build-wasm: adding a deb-src entry ($SRC_LIST)" >&2
    printf 'Types: deb-src\nURIs: http://deb.debian.org/debian\nSuites: bookworm bookworm-updates\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' |
      $SUDO tee "$SRC_LIST" >/dev/null
    $SUDO apt-get update -q >/dev/null
  fi
  (cd "$DEPS" && apt-get source -q speexdsp zlib >/dev/null 2>&1) ||
    { echo "build-wasm: apt-get source speexdsp zlib failed in $DEPS (is deb.debian.org reachable?)" >&2; exit 1; }
fi

emcmake cmake -S . -B build-wasm -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPEECHFACE_WASM_DEPS="$PWD/$DEPS" >/dev/null
cmake --build build-wasm

mkdir -p js/dist
cp build-wasm/wasm/speechface.wasm js/dist/speechface.wasm
cp models/builtin/stem-pooled.sfm models/builtin/stem-pooled-20ms.sfm js/dist/
echo "build-wasm: js/dist/speechface.wasm $(stat -c %s js/dist/speechface.wasm) bytes, js/dist/stem-pooled.sfm $(stat -c %s js/dist/stem-pooled.sfm) bytes" >&2
