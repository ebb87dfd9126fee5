#!/usr/bin/env bash
# Builds the libFuzzer targets (clang-14; the whole library instrumented with ASan + UBSan) in
# build-fuzz/ and runs each on a seed corpus: the hand-made edge cases in tests/fuzz/seeds plus real
# files from ../shared/data (copied at run time, never committed).
#   FUZZ_RUNS      executions per target (default 1000000)
#   FUZZ_SECONDS   time cap per target in seconds (default 1800)
#   FUZZ_TARGETS   which targets (default: all eight)
#   FUZZ_SEED      libFuzzer's random seed (default 0 = from the clock; CI's smoke fixes it)
#   FUZZ_NO_BUILD=1  use build-fuzz/ as it is (parallel campaigns)
# Exit status 1 if any target found a crash, a leak, UB or a timeout (its reproducer is kept in
# build-fuzz/findings/). Prints one line per target with its execution count.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS="${FUZZ_RUNS:-1000000}"
SECS="${FUZZ_SECONDS:-1800}"
SEED="${FUZZ_SEED:-0}"
DATA="${SPEECHFACE_DATA:-../shared/data}"
TARGETS="${FUZZ_TARGETS:-manifest trajectory labels audio model analysis stream request}"
if [ "${FUZZ_NO_BUILD:-0}" != 1 ]; then
  bash scripts/ci/setup.sh >/dev/null  # packages, and the normal build (it makes the seed model)
  cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang-14 \
    -DCMAKE_CXX_COMPILER=clang++-14 -DSPEECHFACE_FUZZ=ON >/dev/null
  cmake --build build-fuzz >/dev/null
fi

C=build-fuzz/corpus
mkdir -p "$C"/{manifest,trajectory,labels,audio,model,analysis,stream,request} build-fuzz/findings
for t in $TARGETS; do
  rm -rf "${C:?}/$t"
  mkdir -p "$C/$t"
  cp tests/fuzz/seeds/$t/* "$C/$t/" 2>/dev/null || true
done
if [ -d "$DATA" ]; then
  cp "$DATA"/stem-e2va/CXY-dev.tsv "$DATA"/fixtures/*/manifest.tsv "$C/manifest/" 2>/dev/null || true
  n=0; for f in "$DATA"/stem-e2va/ema/CXYFNE10.csv "$DATA"/fixtures/*/*/*.csv; do
    [ -f "$f" ] || continue; n=$((n+1)); head -c 6000 "$f" > "$C/trajectory/real$n.csv"; done
  n=0; for f in $(find "$DATA"/fixtures/*/labels -type f | head -8); do
    n=$((n+1)); head -c 4000 "$f" > "$C/labels/real$n.lab"; done
  n=0; for f in $(find "$DATA"/fixtures -name '*.wav' | head -4); do
    n=$((n+1)); head -c 20000 "$f" > "$C/audio/real$n.wav"; done  # a truncated real WAV: header + 0.6 s
fi
python3 - "$C" <<'PY'
import math, os, random, struct, sys, wave
c = sys.argv[1]
def wav(name, rate, ch, width, frames):
    w = wave.open(os.path.join(c, "audio", name), "wb"); w.setnchannels(ch); w.setsampwidth(width); w.setframerate(rate)
    w.writeframes(frames); w.close()
wav("tiny16k.wav", 16000, 1, 2, b"".join(struct.pack("<h", int(8000*math.sin(i/5))) for i in range(800)))
wav("stereo44k.wav", 44100, 2, 2, b"".join(struct.pack("<hh", int(9000*math.sin(i/7)), -3000) for i in range(1000)))
wav("u8_8k.wav", 8000, 1, 1, bytes((128 + int(100*math.sin(i/3))) & 255 for i in range(500)))
# float WAV with NaN / Inf / huge samples (WAVE_FORMAT_IEEE_FLOAT by hand)
samples = [0.1, float("nan"), float("inf"), -float("inf"), 1e30, 5e-45] * 50
data = b"".join(struct.pack("<f", s) for s in samples)
fmt = struct.pack("<HHIIHH", 3, 1, 16000, 64000, 4, 32)
open(os.path.join(c, "audio", "float_nan.wav"), "wb").write(
    b"RIFF" + struct.pack("<I", 4 + 8 + len(fmt) + 8 + len(data)) + b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", len(data)) + data)
n = 481
def frame(name, vals): open(os.path.join(c, "analysis", name), "wb").write(b"".join(struct.pack("<f", v) for v in vals))
frame("zeros", [0.0]*n); frame("nan", [float("nan")]*n); frame("inf", [float("inf"), -float("inf")]*(n//2))
frame("denormal", [1e-42]*n); frame("huge", [3e38, -3e38]*(n//2)); frame("dc", [1.0]*n); frame("clip", [1.0 if i % 40 < 20 else -1.0 for i in range(n)])
frame("tone", [math.sin(2*math.pi*1000*i/16000) for i in range(n)])
random.seed(1); frame("noise", [random.gauss(0, 0.3) for _ in range(n)])
PY
# Seed model: a small labelled model (hprc), and it truncated.
if [ -f "$DATA/fixtures/hprc/labelled.tsv" ]; then
  ./build/cli/speechface train --manifest "$DATA/fixtures/hprc/labelled.tsv" --out "$C/model/hprc.sfm" 2>/dev/null
  head -c 5000 "$C/model/hprc.sfm" > "$C/model/hprc-truncated.sfm"
  # and with Eq. 5 weights (format 4's last fields: a_k and beta), so that mutations reach them
  python3 - "$C/model/hprc.sfm" "$C/model/hprc-weighted.sfm" <<'PY'
import struct, sys, zlib
b = open(sys.argv[1], "rb").read()
head, payload = b[:8], b[20:-4]
version = struct.unpack("<I", b[8:12])[0]
assert version == 4 and payload[-16:] == struct.pack("<Qd", 0, -1.0), "a version 4 model without weights"
a = [4.1, 2.56, 2.56, 2.56, 1.6, .36, .36, .36, .6, 1.6, .36, 1.0, .36, .96, .22, .36, .22, .22, .36, 1.0]
payload = payload[:-16] + struct.pack("<Q", len(a)) + struct.pack("<%df" % len(a), *a) + struct.pack("<d", 0.4)
open(sys.argv[2], "wb").write(head + struct.pack("<IQ", version, len(payload)) + payload + struct.pack("<I", zlib.crc32(payload)))
PY
fi

found=0
for t in $TARGETS; do
  maxlen=8192; [ "$t" = model ] && maxlen=$(( $(stat -c %s "$C/model/hprc.sfm" 2>/dev/null || echo 65536) + 64 ))
  [ "$t" = audio ] && maxlen=32768; [ "$t" = analysis ] && maxlen=2048
  log="build-fuzz/fuzz_$t.log"
  set +e
  (cd build-fuzz/findings && ../tests/fuzz/fuzz_$t -runs="$RUNS" -max_total_time="$SECS" -max_len="$maxlen" -timeout=10 -seed="$SEED" \
     -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$t-" "../corpus/$t") > "$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo 0)
  if [ $rc -ne 0 ]; then found=1; echo "fuzz: $t: FINDING (exit $rc), see $log and build-fuzz/findings/"; tail -30 "$log"
  else echo "fuzz: $t: $execs executions, coverage $cov edges, no findings"; fi
done
exit $found
