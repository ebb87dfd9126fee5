#!/usr/bin/env bash
# Cross-builds speechface for 64-bit Windows with Debian's mingw-w64 into build-windows/ (after
# scripts/ci/setup.sh, which installs mingw-w64 and Wine): speechface.dll + its import libraries and
# .def, libspeechface.a, and the tests ctest runs under Wine (cmake/windows.cmake says what is built and
# what is not yet). zlib and speexdsp are compiled from Debian's source packages (apt-get source into
# build-windows/deps). Makes the Wine prefix the tests share (build-windows/wine). The native build is
# untouched.
#   bash scripts/build-windows.sh && (cd build-windows && ctest)
set -euo pipefail
cd "$(dirname "$0")/.."
for p in g++-mingw-w64-x86-64-posix wine wine64; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
    { echo "build-windows: $p is missing: run scripts/ci/setup.sh" >&2; exit 1; }
done
DEPS=build-windows/deps
bash scripts/fetch-sources.sh "$DEPS" speexdsp zlib
cmake -S . -B build-windows -G Ninja -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/mingw-w64-x86_64.cmake" -DCMAKE_BUILD_TYPE=Release \
  -DSPEECHFACE_SOURCE_DEPS="$PWD/$DEPS" -DSPEECHFACE_LINUX_BUILD="$PWD/build" >/dev/null
cmake --build build-windows
[ -f build-windows/wine/system.reg ] || { echo "build-windows: making the Wine prefix build-windows/wine" >&2; bash scripts/wine-run.sh wineboot --init >/dev/null 2>&1; }
echo "build-windows: $(stat -c %s build-windows/speechface.dll) bytes speechface.dll, $(stat -c %s build-windows/libspeechface.a) bytes libspeechface.a" >&2
