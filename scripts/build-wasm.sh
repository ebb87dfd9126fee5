#!/usr/bin/env bash
# Builds the core as WebAssembly (build-wasm/wasm/speechface.wasm) with Debian's emscripten, and
# lays out the JS package in js/dist/: speechface.wasm beside the built-in model. The native build
# is untouched. zlib and speexdsp are compiled from Debian's source packages (a deb-src entry and
# apt-get source, into build-wasm/deps; emscripten's own "ports" would download from the internet).
#   bash scripts/build-wasm.sh        (after scripts/ci/setup.sh, which installs emscripten)
set -euo pipefail
cd "$(dirname "$0")/.."

for p in emscripten node-acorn dpkg-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
    { echo "build-wasm: $p is missing: run scripts/ci/setup.sh" >&2; exit 1; }
done
# emcc's JS optimizer imports acorn, which Debian installs for Node under /usr/share/nodejs.
export NODE_PATH=/usr/share/nodejs${NODE_PATH:+:$NODE_PATH}

DEPS=build-wasm/deps
bash scripts/fetch-sources.sh "$DEPS" speexdsp zlib

emcmake cmake -S . -B build-wasm -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPEECHFACE_SOURCE_DEPS="$PWD/$DEPS" >/dev/null
cmake --build build-wasm

mkdir -p js/dist
cp build-wasm/wasm/speechface.wasm js/dist/speechface.wasm
cp models/builtin/stem-pooled.sfm models/builtin/stem-pooled-20ms.sfm js/dist/
echo "build-wasm: js/dist/speechface.wasm $(stat -c %s js/dist/speechface.wasm) bytes, js/dist/stem-pooled.sfm $(stat -c %s js/dist/stem-pooled.sfm) bytes" >&2
