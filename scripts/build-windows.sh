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
TOOLCHAIN="$PWD/cmake/mingw-w64-x86_64.cmake"
# zlib and speexdsp are compiled by our CMake (cmake/source-deps.cmake); the io edge's libraries are
# built by their own CMake into one static prefix. liblo comes from trixie: bookworm's liblo 0.31
# source is no longer on the mirror (the API speechface uses is the same in 0.31 and 0.32).
bash scripts/fetch-sources.sh "$DEPS" speexdsp zlib libsndfile libsoxr portaudio19 rtaudio liblo/trixie
PREFIX="$PWD/$DEPS/prefix"
build_dep() {  # NAME SOURCE_SUBDIR CMAKE_ARGS...: configure, build and install one static library once
  local name="$1" src; src="$(compgen -G "$DEPS/$1-[0-9]*/" | head -1)$2"; shift 2
  [ -f "$PREFIX/.built-$name" ] && return 0
  echo "build-windows: $name (from $src)" >&2
  cmake -S "$src" -B "$DEPS/build/$name" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$TOOLCHAIN" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_INSTALL_PREFIX="$PREFIX" -DCMAKE_POLICY_DEFAULT_CMP0091=NEW -Wno-dev "$@" >"$DEPS/build/$name.log" 2>&1 &&
    if [ -n "${DEP_TARGET:-}" ]; then  # one target, copied by the caller (a build whose install needs more)
      cmake --build "$DEPS/build/$name" --target "$DEP_TARGET" >>"$DEPS/build/$name.log" 2>&1
    else
      cmake --build "$DEPS/build/$name" >>"$DEPS/build/$name.log" 2>&1 && cmake --install "$DEPS/build/$name" >>"$DEPS/build/$name.log" 2>&1
    fi ||
    { echo "build-windows: building $name failed: $DEPS/build/$name.log" >&2; tail -20 "$DEPS/build/$name.log" >&2; exit 1; }
  touch "$PREFIX/.built-$name"
}
mkdir -p "$PREFIX" "$DEPS/build"
build_dep libsndfile "" -DBUILD_SHARED_LIBS=OFF -DENABLE_EXTERNAL_LIBS=OFF -DENABLE_MPEG=OFF -DBUILD_PROGRAMS=OFF \
  -DBUILD_EXAMPLES=OFF -DBUILD_TESTING=OFF -DENABLE_CPACK=OFF -DINSTALL_MANPAGES=OFF  # WAV, AIFF, AU, ...: no Ogg/FLAC/MP3 codecs
build_dep libsoxr "" -DBUILD_SHARED_LIBS=OFF -DWITH_OPENMP=OFF -DBUILD_TESTS=OFF -DBUILD_EXAMPLES=OFF -DWITH_LSR_BINDINGS=OFF
# PortAudio 19.6's CMake: MME, WDM-KS and DirectSound (mingw's own dsound.h; it loads dsound.dll itself);
# its WASAPI does not build with mingw (RtAudio's does); ASIO's SDK is not free. It installs only a DLL,
# so the static library and the headers are copied.
if [ ! -f "$PREFIX/.built-portaudio19" ]; then
  DEP_TARGET=portaudio_static build_dep portaudio19 "" -DPA_USE_ASIO=OFF -DPA_USE_DS=ON \
    -DDXSDK_INCLUDE_DIR=/usr/x86_64-w64-mingw32/include -DCMAKE_C_FLAGS=-DCOBJMACROS  # (C COM calls as macros)
  mkdir -p "$PREFIX/lib" "$PREFIX/include"
  cp "$DEPS/build/portaudio19/libportaudio_static.a" "$PREFIX/lib/libportaudio.a"
  cp "$(compgen -G "$DEPS/portaudio19-[0-9]*/" | head -1)"include/*.h "$PREFIX/include/"
fi
build_dep rtaudio "" -DBUILD_SHARED_LIBS=OFF -DRTAUDIO_API_WASAPI=ON -DRTAUDIO_API_DS=ON -DRTAUDIO_API_ASIO=OFF \
  -DRTAUDIO_API_JACK=OFF -DRTAUDIO_API_PULSE=OFF -DRTAUDIO_API_ALSA=OFF -DRTAUDIO_BUILD_TESTING=OFF
build_dep liblo cmake -DWITH_STATIC=ON -DWITH_TOOLS=OFF -DWITH_TESTS=OFF -DWITH_EXAMPLES=OFF -DWITH_CPP_TESTS=OFF -DTHREADING=OFF
rm -f "$PREFIX"/lib/*.dll.a "$PREFIX"/bin/*.dll  # static only: the exe needs nothing but Windows' DLLs
cmake -S . -B build-windows -G Ninja -DCMAKE_TOOLCHAIN_FILE="$TOOLCHAIN" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_FIND_ROOT_PATH="$PREFIX" -DSPEECHFACE_SOURCE_DEPS="$PWD/$DEPS" -DSPEECHFACE_LINUX_BUILD="$PWD/build" >/dev/null
cmake --build build-windows
[ -f build-windows/wine/system.reg ] || { echo "build-windows: making the Wine prefix build-windows/wine" >&2; bash scripts/wine-run.sh wineboot --init >/dev/null 2>&1; }
echo "build-windows: $(stat -c %s build-windows/speechface.dll) bytes speechface.dll, $(stat -c %s build-windows/libspeechface.a) bytes libspeechface.a" >&2
