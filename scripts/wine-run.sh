#!/usr/bin/env bash
# Runs a Windows program under Wine, headless and quiet: ctest's CMAKE_CROSSCOMPILING_EMULATOR for the
# Windows build (cmake/mingw-w64-x86_64.cmake) and the Windows tests' launcher. Its own prefix
# (SPEECHFACE_WINEPREFIX, default build-windows/wine, made on first use: scripts/build-windows.sh makes it
# first, so that parallel tests do not race to), no debug output, no Mono or Gecko install prompts.
set -euo pipefail
export WINEPREFIX="${SPEECHFACE_WINEPREFIX:-$(cd "$(dirname "$0")/.." && pwd)/build-windows/wine}"
export WINEDEBUG="${WINEDEBUG:--all}" WINEDLLOVERRIDES="${WINEDLLOVERRIDES:-mscoree,mshtml=}"
exec wine "$@"
