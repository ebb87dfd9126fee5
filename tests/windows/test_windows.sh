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
#   exe      speechface.exe synth and live --input (CSV with controls) on the same dev utterances at 16
#            and 48 kHz against the Linux build's speechface: the same rows, points within the frames
#            bound, controls within 1e-4; a WAV and a CSV by UTF-8 names in "Zoë's voice/"; a missing
#            file's error names it;
#   vmc      wine speechface.exe live --realtime --sink vmc://127.0.0.1:PORT, received by Linux's oscdump
#            (liblo-tools): one bundle a frame, each its Val messages then exactly one Apply, the names
#            and values (within 1e-4) of the Linux build's run received the same way, vrm0 and arkit;
#   devices  speechface.exe live --list-devices names PortAudio's and RtAudio's Windows host APIs; a
#            live from the default capture device, where Wine gives none, fails at once naming the host
#            APIs and what to do (no crash, no hang);
#   serve    tests/serve/test_serve.py (the WebSocket protocol, origin and Host rules, faults, the drain)
#            against wine speechface.exe serve, stopped by Ctrl+C (SIGINT: see test_serve.py);
#   viewer   tests/serve/test_viewer.py: Linux's headless Chromium (fake microphone) on the viewer
#            that wine speechface.exe serve serves;
#   zip      scripts/release.sh's zip unpacked into a new folder and run there in a fresh Wine prefix:
#            --version, synth of a WAV (the Linux build's frames), serve answering /healthz and the viewer.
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

# Compares two CSVs of synth or live (time_s, pc*, points, then bs_*/vis_* controls): the same rows and
# times, points within the frames bound above (same rule), controls within 1e-4 outside any swap run.
compare_csv() {  # linux.csv windows.csv label
  python3 - "$@" <<'PY'
import csv, sys
a = list(csv.reader(open(sys.argv[1], newline=""))); b = list(csv.reader(open(sys.argv[2], newline="")))
label = sys.argv[3]
assert a[0] == b[0], "%s: headers differ" % label
assert len(a) == len(b) and len(a) > 100, "%s: %d rows on Linux, %d on Windows" % (label, len(a) - 1, len(b) - 1)
h = a[0]
pts = [i for i, c in enumerate(h) if c[-2:] in ("_x", "_y", "_z")]
ctl = [i for i, c in enumerate(h) if c.startswith(("bs_", "vis_"))]
assert pts or ctl, (label, h)  # a --controls-out CSV: time_s and the controls only
dp, dc, runs, run = 0.0, 0.0, [], 0
for x, y in zip(a[1:], b[1:]):
    assert x[0] == y[0], "%s: time %s against %s" % (label, x[0], y[0])
    p = max([abs(float(x[i]) - float(y[i])) for i in pts] or [0.0])
    dp = max(dp, p)
    if p > 1e-3: run += 1
    else:
        if ctl: dc = max(dc, max(abs(float(x[i]) - float(y[i])) for i in ctl))
        if run: runs.append(run); run = 0
if run: runs.append(run)
n = len(a) - 1
print("%s: %d rows, points max %.2e mm (runs over 1e-3 mm: %s), controls max %.2e" % (label, n, dp, runs, dc))
# The CSVs print 4 decimals: two values 1e-8 apart can print 1e-4 apart, so 1e-4 is the bound (+ print noise).
assert dp <= 0.2 and len(runs) <= max(1, n // 100) and all(r <= 7 for r in runs) and dc <= 1e-4 + 1e-9, \
    "%s: points differ by %.3g mm (runs over 1e-3 mm: %s), controls by %.3g" % (label, dp, runs, dc)
PY
}
EXE="$W/speechface.exe"; LCLI="$L/cli/speechface"; MODEL="$SRC/models/builtin/stem-pooled.sfm"
dev_wav() { echo "$DATA/stem-e2va/$(sed -n '2{s/^[^\t]*\t\([^\t]*\).*/\1/p}' "$DATA/stem-e2va/$1-dev.tsv")"; }
# oscdump on a free port, its output in $1; sets OSC_PID and OSC_PORT
start_oscdump() {
  OSC_PORT="$(python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
  oscdump -L "$OSC_PORT" >"$1" 2>&1 & OSC_PID=$!
  sleep 0.3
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
  allowed='^(kernel32|msvcrt|user32|advapi32|shell32|ole32|oleaut32|ws2_32|mswsock|iphlpapi|winmm|dsound|setupapi|mfplat|ksuser|avrt|bcrypt|ucrtbase|api-ms-win-.*)\.dll$'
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
exe)
  [ -x "$LCLI" ] || fail "no Linux build's speechface at $LCLI"
  for spk in CXY DPM JJW; do
    wav="$(dev_wav $spk)"; [ -f "$wav" ] || fail "no dev utterance for $spk ($wav)"
    for rate in 16000 48000; do
      sox "$wav" -r "$rate" -b 16 "$T/in.wav" 2>/dev/null
      "$LCLI" synth --model "$MODEL" --audio "$T/in.wav" --out "$T/lin.csv" --controls-out "$T/linc.csv" 2>/dev/null
      "$RUN" "$EXE" synth --model "$MODEL" --audio "$T/in.wav" --out "$T/win.csv" --controls-out "$T/winc.csv" 2>"$T/win.log" ||
        { cat "$T/win.log" >&2; fail "speechface.exe synth"; }
      compare_csv "$T/lin.csv" "$T/win.csv" "synth $(basename "$wav" .wav) at $rate Hz" || fail "synth frames differ"
      compare_csv "$T/linc.csv" "$T/winc.csv" "synth --controls-out $(basename "$wav" .wav) at $rate Hz" || fail "synth controls differ"
      "$LCLI" live --quiet --input "$T/in.wav" --out "$T/lin.csv" 2>/dev/null
      "$RUN" "$EXE" live --quiet --input "$T/in.wav" --out "$T/win.csv" 2>"$T/win.log" || { cat "$T/win.log" >&2; fail "speechface.exe live --input"; }
      compare_csv "$T/lin.csv" "$T/win.csv" "live --input $(basename "$wav" .wav) at $rate Hz, controls" || fail "live frames differ"
    done
  done
  # UTF-8 names in a folder with a space, given as Windows paths: the audio in, the CSV out.
  dir="$T/Zoë's voice"; mkdir -p "$dir"; cp "$DATA/stem-e2va/audio/CXYFNE11.wav" "$dir/Zoë 1.wav"
  "$LCLI" synth --model "$MODEL" --audio "$dir/Zoë 1.wav" --out "$T/lin.csv" 2>/dev/null
  "$RUN" "$EXE" synth --model "$MODEL" --audio "$(winpath "$dir/Zoë 1.wav")" --out "$(winpath "$dir/Zoë 1.csv")" 2>"$T/win.log" ||
    { cat "$T/win.log" >&2; fail "synth of $(winpath "$dir/Zoë 1.wav")"; }
  [ -f "$dir/Zoë 1.csv" ] || fail "no \"Zoë 1.csv\" written (the wide path did not reach Windows)"
  compare_csv "$T/lin.csv" "$dir/Zoë 1.csv" "synth \"Zoë's voice/Zoë 1.wav\"" || fail "frames differ"
  if "$RUN" "$EXE" synth --model "$MODEL" --audio "$(winpath "$dir/none.wav")" --out "$T/x.csv" 2>"$T/err.log"; then fail "a missing WAV was read"; fi
  grep -q "none.wav: audio file not found" "$T/err.log" || { cat "$T/err.log" >&2; fail "the missing WAV's error does not name it"; }
  [ ! -e "$T/x.csv" ] || fail "a failed synth left $T/x.csv"
  echo "test_windows exe: the error for a missing WAV: $(head -1 "$T/err.log")"
  ;;
vmc)
  wav="$(dev_wav CXY)"
  for names in vrm0 arkit; do
    for side in lin win; do
      start_oscdump "$T/$side.osc"
      if [ $side = lin ]; then cmd=("$LCLI"); else cmd=("$RUN" "$EXE"); fi
      "${cmd[@]}" live --input "$wav" --realtime --sink "vmc://127.0.0.1:$OSC_PORT" --vmc-names $names 2>"$T/$side.log" ||
        { kill $OSC_PID; cat "$T/$side.log" >&2; fail "$side live --sink vmc ($names)"; }
      sleep 0.5; kill $OSC_PID; wait $OSC_PID 2>/dev/null || true
      sed -n 's/.*summary: \([0-9]*\) frames emitted.*/\1/p' "$T/$side.log" >"$T/$side.n"
    done
    python3 - "$T/lin.osc" "$T/win.osc" "$(cat "$T/lin.n")" "$(cat "$T/win.n")" "$names" <<'PY' || fail "VMC bundles differ ($names)"
import sys
def bundles(path):  # oscdump -L: "TIMETAG /path types args..." per message; a bundle's messages share the timetag line order
    out, cur = [], []
    for line in open(path):
        f = line.split()
        if len(f) < 2 or not f[1].startswith("/VMC/"): continue
        if f[1] == "/VMC/Ext/Blend/Val":
            assert f[2] == "sf", line; cur.append((f[3].strip('"'), float(f[4])))
        elif f[1] == "/VMC/Ext/Blend/Apply":
            out.append(cur); cur = []
        else: raise AssertionError("unexpected message: " + line)
    assert not cur, "Val messages after the last Apply"
    return out
a, b = bundles(sys.argv[1]), bundles(sys.argv[2]); n_lin, n_win, names = int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
assert len(a) == n_lin and len(b) == n_win, "Apply messages: Linux %d of %d frames, Windows %d of %d" % (len(a), n_lin, len(b), n_win)
assert n_lin == n_win, (n_lin, n_win)
d = 0.0
for x, y in zip(a, b):
    assert [k for k, _ in x] == [k for k, _ in y], (x, y)
    d = max(d, max(abs(u - v) for (_, u), (_, v) in zip(x, y)))
want = {"vrm0": ["A", "I", "U", "E", "O"], "arkit": ["jawOpen"]}[names]
assert all(w in [k for k, _ in a[0]] for w in want), a[0]
assert d <= 1e-4 and max(v for x in b for _, v in x) > 0.3, d
print("test_windows vmc: %s: %d bundles from wine speechface.exe received by oscdump, each %d Val then one Apply; names equal Linux's, values within %.1e" % (names, len(b), len(b[0]), d))
PY
  done
  ;;
devices)
  timeout 120 "$RUN" "$EXE" live --list-devices >"$T/list.txt" 2>"$T/list.err" || { cat "$T/list.err" >&2; fail "live --list-devices"; }
  cat "$T/list.txt"
  grep -q "^portaudio: .*host APIs: .*MME.*Windows DirectSound.*Windows WDM-KS" "$T/list.txt" || fail "PortAudio's Windows host APIs not listed"
  grep -q "^rtaudio: .*host APIs: WASAPI, DirectSound" "$T/list.txt" || fail "RtAudio's Windows host APIs not listed"
  for backend in portaudio rtaudio; do
    n="$(sed -n "s/^$backend: \([0-9]*\) devices.*/\1/p" "$T/list.txt")"
    if [ "$n" != 0 ]; then
      # Wine found a capture device: a short live from the default one must run and emit frames.
      timeout 60 "$RUN" "$EXE" live --backend $backend --duration 2 --out "$T/dev.csv" 2>"$T/dev.log" || { cat "$T/dev.log" >&2; fail "$backend live from Wine's default device"; }
      [ "$(wc -l <"$T/dev.csv")" -gt 60 ] || fail "$backend: fewer than 60 frames in 2 s from Wine's default device"
      echo "test_windows devices: $backend: $(($(wc -l <"$T/dev.csv") - 1)) frames from Wine's default capture device"
      continue
    fi
    start=$(date +%s)
    rc=0; timeout 60 "$RUN" "$EXE" live --backend $backend --duration 2 >/dev/null 2>"$T/dev.log" || rc=$?
    [ $rc = 1 ] || { cat "$T/dev.log" >&2; fail "$backend with no device: exit $rc (wanted 1: an error, not a crash or a hang)"; }
    grep -q "speechface: error: $backend: no input device on its host APIs (.*): check Windows' Sound settings" "$T/dev.log" ||
      { cat "$T/dev.log" >&2; fail "$backend: the no-device error does not name the host APIs and what to do"; }
    echo "test_windows devices: $backend, no device under Wine here, in $(( $(date +%s) - start )) s: $(grep 'speechface: error' "$T/dev.log")"
  done
  # A real microphone for Wine: its ALSA driver's default PCM routed (alsa-plugins' jack PCM, through
  # HOME's .asoundrc) to a JACK server (dummy backend, paced) where jack_player plays a real utterance.
  # speechface.exe then captures through PortAudio's MME and DirectSound, as on a Windows PC.
  JP="$L/tests/jack_player"; [ -x "$JP" ] || fail "no jack_player in $L/tests"
  [ -f /usr/lib/x86_64-linux-gnu/alsa-lib/libasound_module_pcm_jack.so ] || fail "alsa-plugins' jack PCM is missing (scripts/ci/setup.sh installs libasound2-plugins)"
  export JACK_DEFAULT_SERVER="sfwine$$" JACK_NO_AUDIO_RESERVATION=1 HOME="$T/home"
  mkdir -p "$HOME"
  printf 'pcm.!default { type plug slave.pcm "sfjack" }\npcm.sfjack { type jack capture_ports { 0 "sfwinmic:out" } playback_ports { 0 "system:playback_1" } }\n' >"$HOME/.asoundrc"
  jackd -n "$JACK_DEFAULT_SERVER" --no-realtime -d dummy -r 48000 -p 256 >"$T/jackd.log" 2>&1 & JACKD=$!
  trap 'kill $(jobs -p | grep -vx $JACKD) 2>/dev/null || true; sleep 0.5; kill $JACKD 2>/dev/null || true; rm -rf "$T"' EXIT
  for _ in $(seq 1 100); do jack_lsp >/dev/null 2>&1 && break; sleep 0.1; done
  jack_lsp >/dev/null 2>&1 || { cat "$T/jackd.log" >&2; fail "jackd (dummy backend) did not start"; }
  timeout 120 "$RUN" "$EXE" live --list-devices >"$T/list2.txt" 2>/dev/null || fail "live --list-devices with Wine's ALSA routed to JACK"
  cat "$T/list2.txt"
  grep -q "(MME) inputs [1-9]" "$T/list2.txt" && grep -q "(Windows DirectSound) inputs [1-9]" "$T/list2.txt" ||
    fail "PortAudio lists no MME or DirectSound input with Wine's ALSA routed to JACK"
  wav="$DATA/stem-e2va/audio/CXYFNE11.wav"
  "$LCLI" synth --model "$MODEL" --audio "$wav" --smoother causal-triangular --energy-ref live --out "$T/off.csv" 2>/dev/null
  sox "$wav" -r 48000 -b 16 "$T/mic48.wav" 2>/dev/null
  for dev in "" "In: default (Windows DirectSound)"; do
    "$JP" "$T/mic48.wav" sfwinmic 1.0 >"$T/player.log" 2>&1 & player=$!
    for _ in $(seq 1 50); do jack_lsp 2>/dev/null | grep "sfwinmic:out" >/dev/null && break; sleep 0.1; done
    timeout 60 "$RUN" "$EXE" live ${dev:+--device "$dev"} --duration 6 --out "$T/cap.csv" 2>"$T/cap.log" ||
      { grep -v "^ALSA lib" "$T/cap.log" >&2; fail "live from ${dev:-the default device} (Wine -> ALSA -> JACK)"; }
    wait $player || true
    python3 - "$T/off.csv" "$T/cap.csv" "$T/cap.log" "${dev:-the default device (MME)}" <<'PY' || fail "capture from ${dev:-the default device} under Wine"
import csv, re, sys
def aperture(path):
    rows = list(csv.reader(open(path))); h = rows[0]; u, l = h.index("UL_z"), h.index("LL_z")
    return [float(r[u]) - float(r[l]) for r in rows[1:]]
off, cap = aperture(sys.argv[1]), aperture(sys.argv[2]); log = open(sys.argv[3]).read(); what = sys.argv[4]
def pearson(a, b):
    n = len(a); ma, mb = sum(a) / n, sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b)); saa = sum((x - ma) ** 2 for x in a); sbb = sum((y - mb) ** 2 for y in b)
    return sab / (saa * sbb) ** 0.5 if saa > 0 and sbb > 0 else 0.0
# the utterance starts about 1 s in (the player's lead) plus the device's start: the best lag up to 3 s
best = max((pearson(off, cap[k:k + len(off)]), k) for k in range(0, len(cap) - len(off) + 1))
m = re.search(r"summary: (\d+) frames emitted.*idle wake-ups analysis (\d+), sink (\d+)", log)
assert m, log[-500:]
frames, wa, ws = int(m.group(1)), int(m.group(2)), int(m.group(3))
print("test_windows devices: %s, Wine -> ALSA -> JACK: %d frames in 6 s, aperture r %.3f with offline synthesis at lag %d frames; idle wake-ups analysis %d, sink %d" % (what, frames, best[0], best[1], wa, ws))
assert frames >= 330, "%d frames in 6 s" % frames
assert best[0] >= 0.9, "aperture r %.3f" % best[0]
# idle threads sleep (mingw's nanosleep made 0.5 ms sleeps Sleep(0): a million wake-ups in 7 s)
assert wa < 700 * 6 and ws < 150 * 6, (wa, ws)
PY
  done
  # RtAudio's WASAPI capture under Wine 8 stops at start (its resampler, Media Foundation's, through
  # winegstreamer): whatever it does, it ends by itself, with frames or with an error naming the stream.
  "$JP" "$T/mic48.wav" sfwinmic 1.0 >"$T/player.log" 2>&1 & player=$!
  rc=0; timeout 60 "$RUN" "$EXE" live --backend rtaudio --duration 4 --out "$T/rt.csv" 2>"$T/rt.log" || rc=$?
  kill $player 2>/dev/null; wait $player 2>/dev/null || true
  if [ $rc = 0 ]; then
    [ "$(wc -l <"$T/rt.csv")" -gt 200 ] || fail "rtaudio: fewer than 200 frames in 4 s"
    echo "test_windows devices: rtaudio (WASAPI) under Wine: $(($(wc -l <"$T/rt.csv") - 1)) frames"
  else
    [ $rc = 1 ] && grep -q "speechface: error: rtaudio: stream on 'In: default (wasapi)'" "$T/rt.log" ||
      { grep -v "^ALSA lib" "$T/rt.log" >&2; fail "rtaudio under Wine: exit $rc without the error naming the stream"; }
    echo "test_windows devices: rtaudio (WASAPI) under Wine: $(grep 'speechface: error' "$T/rt.log")"
  fi
  ;;
serve)
  SF_STOP_SIGNAL=INT /usr/bin/python3 "$SRC/tests/serve/test_serve.py" "$W/speechface-wine" "$DATA" || fail "test_serve.py against wine speechface.exe serve"
  ;;
viewer)
  /usr/bin/python3 "$SRC/tests/serve/test_viewer.py" "$W/speechface-wine" "$DATA/stem-e2va/audio/CXYFNE11.wav" || fail "test_viewer.py against wine speechface.exe serve"
  ;;
zip)
  bash "$SRC/scripts/release.sh" "$T/rel" >"$T/release.log" 2>&1 || { cat "$T/release.log" >&2; fail "scripts/release.sh"; }
  cat "$T/release.log"
  zip="$(ls "$T"/rel/speechface-*-windows-x86_64.zip)"; tgz="$(ls "$T"/rel/speechface-*-linux-x86_64.tar.gz)"
  (cd "$T/rel" && sha256sum --quiet -c "$(basename "$zip").sha256" "$(basename "$tgz").sha256") || fail "a SHA-256 file does not match its archive"
  version="$(sed -n 's/^project(speechface VERSION \([0-9.]*\).*/\1/p' "$SRC/CMakeLists.txt")"
  # Unpacked into a folder with a space, run from there in a Wine prefix made for it (nothing else in it).
  mkdir -p "$T/unpacked here"; (cd "$T/unpacked here" && unzip -q "$zip") || fail "unzip"
  top="$T/unpacked here/$(basename "$zip" .zip)"
  for f in bin/speechface.exe bin/speechface.dll lib/speechface.lib lib/libspeechface.dll.a lib/speechface.def lib/libspeechface.a \
           include/speechface/speechface.h share/speechface/models/stem-pooled.sfm share/speechface/web/index.html \
           share/speechface/web/vendor/three.module.js examples/c/example.c README-windows.txt; do
    [ -f "$top/$f" ] || fail "the zip lacks $f"
  done
  export SPEECHFACE_WINEPREFIX="$T/fresh-prefix"
  start=$(date +%s)
  out="$(cd "$top" && "$RUN" bin/speechface.exe --version 2>/dev/null | tr -d '\r')"
  [ "$out" = "speechface $version" ] || fail "speechface.exe --version printed '$out', not 'speechface $version'"
  [ -d "$T/fresh-prefix/drive_c" ] || fail "the fresh Wine prefix was not used"
  echo "test_windows zip: --version in a fresh prefix ($(( $(date +%s) - start )) s with its creation): $out"
  sox "$DATA/stem-e2va/audio/CXYFNE11.wav" -r 48000 -b 16 "$T/u48.wav" 2>/dev/null
  "$LCLI" synth --model "$MODEL" --audio "$T/u48.wav" --out "$T/lin.csv" 2>/dev/null
  (cd "$top" && "$RUN" bin/speechface.exe synth --model 'share\speechface\models\stem-pooled.sfm' --audio "$(winpath "$T/u48.wav")" --out out.csv 2>"$T/zs.log") ||
    { cat "$T/zs.log" >&2; fail "synth from the unpacked zip"; }
  compare_csv "$T/lin.csv" "$top/out.csv" "synth from the unpacked zip, 48 kHz" || fail "the zip's synth differs from Linux's"
  port="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
  (cd "$top" && exec "$RUN" bin/speechface.exe serve --listen "127.0.0.1:$port" 2>"$T/zserve.log") & pid=$!
  ok=""; for _ in $(seq 1 100); do curl -sf "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && { ok=1; break; }; sleep 0.2; done
  [ -n "$ok" ] || { kill $pid 2>/dev/null; cat "$T/zserve.log" >&2; fail "serve from the unpacked zip did not answer /healthz"; }
  curl -sf "http://127.0.0.1:$port/" | grep "<title>" >/dev/null || { kill $pid; fail "serve from the zip: no viewer page at /"; }
  curl -sf "http://127.0.0.1:$port/vendor/three.module.js" >/dev/null || { kill $pid; fail "serve from the zip: no three.js at /vendor/"; }
  sleep 2; kill -INT $pid; wait $pid || fail "serve from the zip: exit $? on Ctrl+C (SIGINT)"
  grep -q "viewer files from .*unpacked here.*share.speechface.web" "$T/zserve.log" || { cat "$T/zserve.log" >&2; fail "serve did not take the zip's share/speechface/web"; }
  grep -q "stopped (signal 2), streams drained" "$T/zserve.log" || { cat "$T/zserve.log" >&2; fail "serve from the zip did not drain on Ctrl+C"; }
  echo "test_windows zip: serve from the unpacked folder answered /healthz, / and /vendor/, then stopped on Ctrl+C: $(grep 'viewer files' "$T/zserve.log")"
  unset SPEECHFACE_WINEPREFIX
  # The Linux archive: unpacked, its program runs and gives the build's frames.
  mkdir -p "$T/lin-unpacked"; tar -C "$T/lin-unpacked" -xzf "$tgz"
  ltop="$T/lin-unpacked/$(basename "$tgz" .tar.gz)"
  [ "$("$ltop/bin/speechface" --version)" = "speechface $version" ] || fail "the tar.gz's speechface --version"
  "$ltop/bin/speechface" synth --model "$ltop/share/speechface/models/stem-pooled.sfm" --audio "$T/u48.wav" --out "$T/tgz.csv" 2>/dev/null
  cmp -s "$T/lin.csv" "$T/tgz.csv" || fail "the tar.gz's synth differs from the build's"
  echo "test_windows zip: $(basename "$zip") $(stat -c %s "$zip") bytes, $(basename "$tgz") $(stat -c %s "$tgz") bytes"
  ;;
*) fail "usage: test_windows.sh frames|imports|example|exe|vmc|devices|serve|viewer|zip" ;;
esac
echo "test_windows $WHAT: ok"
