#!/usr/bin/env bash
# The Windows build under Wine against the Linux build (ctest in build-windows: Windows.*):
#   frames   capi_frames.exe (the C API through speechface.dll) on STEM-E2VA dev utterances of three
#            speakers at 16, 44.1 and 48 kHz, the default and the low-latency preset, against the Linux
#            build's capi_frames on the same samples: the same frame indices, points within the bound
#            below, controls within 1e-4; a model loaded by a UTF-8 name ("Zoë's voice/model.sfm", a
#            folder with a space) gives the built-in's frames;
#   imports  speechface.dll and every .exe import Windows' own DLLs only (objdump -p); the DLL exports
#            exactly the functions speechface.def lists, all speechface_*; speechface.lib imports them;
#   example  cmake --install to a prefix that is then moved; examples/c built by mingw against it with
#            CMake find_package, pkg-config, pkg-config --static (no DLL) and the MSVC import library
#            speechface.lib; each run under Wine gives the Linux build's frames.
# env: SPEECHFACE_WINDOWS_BUILD, SPEECHFACE_LINUX_BUILD, SPEECHFACE_DATA, SPEECHFACE_SOURCE (ctest sets them).
set -euo pipefail
WHAT="$1"
W="$SPEECHFACE_WINDOWS_BUILD"; L="$SPEECHFACE_LINUX_BUILD"; DATA="$SPEECHFACE_DATA"; SRC="$SPEECHFACE_SOURCE"
RUN="$SRC/scripts/wine-run.sh"
T="$(mktemp -d /tmp/speechface-windows.XXXXXX)"
trap 'rm -rf "$T"' EXIT
fail() { echo "test_windows $WHAT: FAIL: $*" >&2; exit 1; }
MINGW=x86_64-w64-mingw32
winpath() { echo "Z:$1" | tr / '\\'; }  # Wine's Z: drive is the Unix root

[ -x "$L/tests/capi_frames" ] || fail "no Linux build's capi_frames in $L/tests (scripts/ci/setup.sh builds it)"
[ -d "$DATA/stem-e2va/audio" ] || fail "no data in $DATA"

# Compares two capi_frames outputs: index, aperture, points (%.17g), controls (%.9g).
compare() {  # linux.txt windows.txt label
  python3 - "$@" <<'PY'
import sys
a = [l.split() for l in open(sys.argv[1]) if l.strip()]; b = [l.split() for l in open(sys.argv[2]) if l.strip()]
label = sys.argv[3]
assert len(a) == len(b) and len(a) > 100, "%s: %d frames on Linux, %d on Windows" % (label, len(a), len(b))
n_ctl = 17  # SPEECHFACE_NUM_CONTROLS, the last columns
dp, dc, runs, run = 0.0, 0.0, [], 0
for x, y in zip(a, b):
    assert x[0] == y[0], "%s: frame index %s against %s" % (label, x[0], y[0])
    p = max(abs(float(u) - float(v)) for u, v in zip(x[1:-n_ctl], y[1:-n_ctl]))
    c = max(abs(float(u) - float(v)) for u, v in zip(x[-n_ctl:], y[-n_ctl:]))
    dp = max(dp, p)
    if p > 1e-3: run += 1
    else:
        dc = max(dc, c)
        if run: runs.append(run); run = 0
if run: runs.append(run)
# The bound: the Linux build runs the x86-64-v3/v4 clones (FMA), Windows the plain x86-64 one (no FMA:
# dsp/kernels.h), so the last bits differ (measured on the dev utterances: at most 1.1e-4 mm). As between the wasm and native
# builds, a codeword at the edge of the K nearest may then swap on a rare analysis frame, a step the
# 100 ms triangle spreads over up to 7 frames: every frame within 0.2 mm, the frames over 1e-3 mm at most
# one run a 100 frames, none longer than 7; the controls within 1e-4 outside them.
print("%s: %d frames, points max %.2e mm (runs over 1e-3 mm: %s), controls max %.2e" % (label, len(a), dp, runs, dc))
assert dp <= 0.2 and len(runs) <= max(1, len(a) // 100) and all(r <= 7 for r in runs) and dc <= 1e-4, \
    "%s: points differ by %.3g mm (runs over 1e-3 mm: %s), controls by %.3g" % (label, dp, runs, dc)
PY
}

case "$WHAT" in
frames)
  # the first dev utterance of each speaker (the manifests' second line)
  for spk in CXY DPM JJW; do
    wav="$DATA/stem-e2va/$(sed -n '2{s/^[^\t]*\t\([^\t]*\).*/\1/p}' "$DATA/stem-e2va/$spk-dev.tsv")"
    [ -f "$wav" ] || fail "no dev utterance for $spk ($wav)"
    for rate in 16000 44100 48000; do
      sox "$wav" -r "$rate" -t f32 -c 1 "$T/in.f32" 2>/dev/null
      for preset in "" --low-latency; do
        "$L/tests/capi_frames" "$rate" $preset <"$T/in.f32" >"$T/lin.txt" 2>/dev/null
        "$RUN" "$W/capi_frames.exe" "$rate" $preset <"$T/in.f32" >"$T/win.txt" 2>"$T/win.log" || { cat "$T/win.log" >&2; fail "capi_frames.exe $rate $preset"; }
        compare "$T/lin.txt" "$T/win.txt" "$(basename "$wav" .wav) at $rate Hz${preset:+ $preset}" || fail "frames differ"
      done
    done
  done
  # A model by a UTF-8 name in a folder with a space: the wide path reaches Windows.
  dir="$T/Zoë's voice"; mkdir -p "$dir"; cp "$SRC/models/builtin/stem-pooled.sfm" "$dir/model.sfm"
  sox "$DATA/stem-e2va/audio/CXYFNE11.wav" -r 16000 -t f32 -c 1 "$T/in.f32" 2>/dev/null
  "$L/tests/capi_frames" 16000 <"$T/in.f32" >"$T/lin.txt" 2>/dev/null
  "$RUN" "$W/capi_frames.exe" 16000 --model "$(winpath "$dir/model.sfm")" <"$T/in.f32" >"$T/win.txt" 2>"$T/win.log" \
    || { cat "$T/win.log" >&2; fail "the model by the name $(winpath "$dir/model.sfm")"; }
  compare "$T/lin.txt" "$T/win.txt" "model from \"Zoë's voice/model.sfm\"" || fail "frames differ"
  # ... and a missing one is an error naming it, not a crash.
  if "$RUN" "$W/capi_frames.exe" 16000 --model "$(winpath "$dir/none.sfm")" <"$T/in.f32" >/dev/null 2>"$T/err.log"; then fail "a missing model loaded"; fi
  grep -q "none.sfm: cannot open model file" "$T/err.log" || { cat "$T/err.log" >&2; fail "the missing model's error does not name it"; }
  echo "test_windows frames: the error for a missing model: $(head -1 "$T/err.log")"
  ;;
imports)
  allowed='^(kernel32|msvcrt|user32|advapi32|shell32|ole32|oleaut32|ws2_32|mswsock|winmm|bcrypt|ucrtbase|api-ms-win-.*)\.dll$'
  for f in "$W/speechface.dll" "$W"/*.exe; do
    dlls="$($MINGW-objdump -p "$f" | sed -n 's/^\s*DLL Name: //p' | tr 'A-Z' 'a-z' | sort -u | grep -vx speechface.dll || true)"
    [ -n "$dlls" ] || fail "$(basename "$f"): no import table read"
    bad="$(echo "$dlls" | grep -Ev "$allowed" || true)"
    [ -z "$bad" ] || fail "$(basename "$f") imports $(echo $bad) (not Windows' own: link it statically)"
    echo "test_windows imports: $(basename "$f"): $(echo $dlls)"
  done
  want="$(sed -n 's/^  \(speechface_[a-z0-9_]*\)$/\1/p' "$W/speechface.def" | sort)"
  [ "$(echo "$want" | wc -l)" -ge 20 ] || fail "speechface.def lists $(echo "$want" | wc -l) functions"
  got="$($MINGW-objdump -p "$W/speechface.dll" | awk '/Ordinal\/Name Pointer/{t=1; next} t && /^[ \t]*\[/{print $NF} t && /^$/{t=0}' | sort)"
  [ "$got" = "$want" ] || fail "speechface.dll exports $(echo $got | wc -w) names, not the .def's $(echo $want | wc -w): $(diff <(echo "$want") <(echo "$got") | tr '\n' ' ')"
  $MINGW-nm "$W/speechface.lib" >"$T/lib.nm"
  for fn in $want; do
    grep -q " I __imp_$fn\$" "$T/lib.nm" || fail "speechface.lib does not import $fn"
  done
  echo "test_windows imports: speechface.dll exports the $(echo "$want" | wc -l) functions of speechface.def; speechface.lib imports each"
  ;;
example)
  cmake --install "$W" --prefix "$T/p1" >/dev/null
  mv "$T/p1" "$T/moved"; P="$T/moved"
  for f in bin/speechface.dll lib/libspeechface.dll.a lib/speechface.lib lib/speechface.def lib/libspeechface.a \
           include/speechface/speechface.h lib/pkgconfig/speechface.pc lib/cmake/speechface/speechfaceConfig.cmake \
           share/speechface/models/stem-pooled.sfm; do
    [ -e "$P/$f" ] || fail "missing $f in the installed prefix"
  done
  grep -rq "$T/p1" "$P/lib/pkgconfig" "$P/lib/cmake" && fail "the package records its install prefix (not relocatable)"
  cc="$MINGW-gcc-posix"
  cmake -S "$SRC/examples/c" -B "$T/ex-cmake" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$SRC/cmake/mingw-w64-x86_64.cmake" \
    -DCMAKE_PREFIX_PATH="$P" -DCMAKE_FIND_ROOT_PATH="$P" >/dev/null || fail "cmake configure of examples/c"
  cmake --build "$T/ex-cmake" >/dev/null || fail "cmake build of examples/c"
  mkdir -p "$T/ex"; cp "$T/ex-cmake/example.exe" "$T/ex/example-cmake.exe"
  export PKG_CONFIG_LIBDIR="$P/lib/pkgconfig" PKG_CONFIG_PATH=
  $cc -O2 "$SRC/examples/c/example.c" $(pkg-config --cflags --libs speechface) -o "$T/ex/example-pkg.exe" || fail "pkg-config build"
  $cc -O2 -static "$SRC/examples/c/example.c" $(pkg-config --cflags speechface) "$P/lib/libspeechface.a" $(pkg-config --static --libs-only-l speechface | sed 's/-lspeechface//') \
    -o "$T/ex/example-static.exe" || fail "static build"
  $cc -O2 "$SRC/examples/c/example.c" $(pkg-config --cflags speechface) "$P/lib/speechface.lib" -o "$T/ex/example-lib.exe" || fail "build against speechface.lib"
  cp "$P/bin/speechface.dll" "$T/ex/"  # beside the programs, as a Windows user puts it
  $MINGW-objdump -p "$T/ex/example-static.exe" >"$T/static.p"
  if grep -qi "DLL Name: speechface.dll" "$T/static.p"; then fail "example-static.exe imports speechface.dll"; fi
  sox "$DATA/stem-e2va/audio/CXYFNE11.wav" -r 16000 -t f32 -c 1 "$T/in.f32" 2>/dev/null
  "$L/tests/capi_frames" 16000 <"$T/in.f32" >"$T/lin.txt" 2>/dev/null
  for ex in example-cmake example-pkg example-static example-lib; do
    (cd "$T/ex" && "$RUN" "$ex.exe" 16000 <"$T/in.f32" >"$T/$ex.txt" 2>"$T/$ex.log") || { cat "$T/$ex.log" >&2; fail "$ex.exe"; }
    python3 - "$T/lin.txt" "$T/$ex.txt" "$ex" <<'PY' || fail "$ex: frames differ from Linux"
import sys
a = [l.split() for l in open(sys.argv[1]) if l.strip()]; b = [l.split() for l in open(sys.argv[2]) if l.strip()]
assert len(a) == len(b) > 100, (len(a), len(b))
for x, y in zip(a, b):  # the example prints index, pose time, aperture and jawOpen (%.4f)
    assert x[0] == y[0] and abs(float(x[1]) - float(y[2])) <= 1e-3 + 5e-5 and abs(float(x[-17]) - float(y[3])) <= 1e-4 + 5e-5, (x[:2], y)
print("test_windows example: %s.exe under Wine: %d frames, equal to Linux's" % (sys.argv[3], len(a)))
PY
  done
  ;;
*) fail "usage: test_windows.sh frames|imports|example" ;;
esac
echo "test_windows $WHAT: ok"
