#!/usr/bin/env bash
# Installs every Debian package the build, tests and demo need (idempotent, non-interactive,
# quick when already installed), then configures and builds into build/.
set -euo pipefail
cd "$(dirname "$0")/../.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libsndfile1-dev libsoxr-dev libcli11-dev nlohmann-json3-dev zlib1g-dev
  portaudio19-dev librtaudio-dev libasound2-dev libspeexdsp-dev libconcurrentqueue-dev liblo-dev libjack-jackd2-dev
  libgtest-dev libgmock-dev libbenchmark-dev libsptk-dev
  libboost-dev
  jackd2 espeak-ng python3 sox liblo-tools
  chromium chromium-driver python3-selenium python3-pil python3-websockets python3-jsonschema
  python3-numpy python3-setuptools python3-wheel python3-venv python3-build python3-pytest blender
  haproxy prometheus curl
  clang-14 libclang-rt-14-dev
  emscripten node-acorn node-typescript dpkg-dev
  g++-mingw-w64-x86-64-posix wine wine64 zip unzip libasound2-plugins gstreamer1.0-plugins-base
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# npm fetches the viewer's three.js (scripts/web-deps.sh); Node may come from Debian or elsewhere.
command -v npm >/dev/null || missing+=(nodejs npm)
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  # jackd2 asks about real-time priority on install; answer no without a prompt.
  echo "jackd2 jackd/tweak_rt_limits boolean false" | $SUDO debconf-set-selections
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The viewer's 3-D head: three.js and three-vrm, pinned in web/package-lock.json, into web/vendor/.
bash scripts/web-deps.sh
BUILD_TYPE="${BUILD_TYPE:-Release}"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" >/dev/null
cmake --build build
# The browser build (js/dist/: speechface.wasm and the model), which the wasm and browser tests use.
bash scripts/build-wasm.sh
