#!/usr/bin/env bash
# The Python package as a user installs it: a venv (Debian's python3 with its system packages: numpy,
# setuptools, pytest; nothing from PyPI), `pip install --no-build-isolation ./python` (the library
# copied inside from BUILD), then pytest on python/tests against the installed package, from outside
# the source tree. Also builds the wheel (python3 -m build --no-isolation) and checks what it holds.
#   tests/python/run.sh BUILD_DIR SOURCE_DIR DATA_DIR
set -euo pipefail
BUILD="$(cd "$1" && pwd)"; SRC="$(cd "$2" && pwd)"; DATA="$(cd "$3" && pwd)"
T="$(mktemp -d /tmp/speechface-python.XXXXXX)"; trap 'rm -rf "$T"' EXIT
fail() { echo "python: FAIL: $*" >&2; exit 1; }
/usr/bin/python3 -c "import numpy, pytest, setuptools" 2>/dev/null || fail "python3-numpy, python3-pytest or python3-setuptools is missing (scripts/ci/setup.sh installs them)"
cp -r "$SRC/python" "$T/src"  # a copy: the build writes build/ and *.egg-info beside setup.py
export SPEECHFACE_LIBRARY="$BUILD/libspeechface.so.0"
/usr/bin/python3 -m venv --system-site-packages "$T/venv"
"$T/venv/bin/pip" install -q --no-build-isolation --no-index "$T/src" || fail "pip install ./python"
(cd "$T/src" && /usr/bin/python3 -m build --no-isolation --wheel --outdir "$T/dist" >"$T/build.log" 2>&1) || { cat "$T/build.log" >&2; fail "python3 -m build --wheel"; }
whl="$(ls "$T"/dist/speechface-*.whl)"
case "$(basename "$whl")" in speechface-*-py3-none-linux_x86_64.whl) ;; *) fail "the wheel's tag: $(basename "$whl") (wanted py3-none-linux_x86_64)";; esac
/usr/bin/python3 -m zipfile -l "$whl" >"$T/wheel.txt"  # to a file: grep -q on a pipe ends the lister early (SIGPIPE)
grep -q "speechface/_lib/libspeechface.so.0" "$T/wheel.txt" || fail "the wheel lacks speechface/_lib/libspeechface.so.0"
grep -q "speechface/py.typed" "$T/wheel.txt" || fail "the wheel lacks py.typed"
echo "python: $(basename "$whl") $(stat -c %s "$whl") bytes"
unset SPEECHFACE_LIBRARY  # the installed package must find its own library
where="$(cd "$T" && "$T/venv/bin/python" -c 'import speechface, os; print(os.path.dirname(speechface.__file__))')"
case "$where" in "$T/venv/"*) ;; *) fail "speechface imported from $where, not the venv";; esac
cd "$T" && SPEECHFACE_DATA="$DATA" SPEECHFACE_CAPI_FRAMES="$BUILD/tests/capi_frames" SPEECHFACE_CLI="$BUILD/cli/speechface" SPEECHFACE_MODEL_FILE="$SRC/models/builtin/stem-pooled.sfm" \
  "$T/venv/bin/python" -m pytest -q -p no:cacheprovider "$SRC/python/tests"
