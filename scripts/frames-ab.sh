#!/usr/bin/env bash
# Are two builds' frames byte-identical? A refactor's check (issue 47: the synchronous core), on the
# three STEM-E2VA speakers' first dev utterances at 16 and 48 kHz, through every way in:
#   synth (the built-in model's file), live --input, live --input --low-latency, the C API
#   (tests/capi_frames, %.17g), the C API's low-latency preset, and with two repos given the wasm
#   build in Node (js/src/core.js analyze, default and lowLatency on the 20 ms twin).
#   bash scripts/frames-ab.sh OLD_REPO NEW_REPO   (each built: build/ and js/dist/)
# Prints one line per case ("identical N lines" or "DIFFER") and exits 1 if any differs.
set -euo pipefail
old=$(realpath "$1") new=$(realpath "$2")
data=${SPEECHFACE_DATA_DIR:-$(realpath "$(dirname "$0")/../../shared/data")}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
model="$new/models/builtin/stem-pooled.sfm"
differ=0
same() {  # name file-old file-new
  if cmp -s "$2" "$3"; then echo "$1: identical $(wc -l <"$3") lines"; else echo "$1: DIFFER"; differ=1; fi
}
for utt in CXYFNE11 DPMIA11 JJWMIA11; do
  wav="$data/stem-e2va/audio/$utt.wav"
  [ -f "$wav" ] || { echo "frames-ab: $wav missing" >&2; exit 2; }
  for rate in 16000 48000; do
    in="$tmp/$utt-$rate.wav"
    sox "$wav" -b 32 -e floating-point -r "$rate" "$in" 2>/dev/null
    sox "$in" -t f32 "$tmp/$utt-$rate.f32" 2>/dev/null
    for side in old new; do
      b="${!side}/build"
      "$b/cli/speechface" synth --model "$model" --audio "$in" --out "$tmp/synth-$side.csv" 2>/dev/null
      "$b/cli/speechface" live --input "$in" --out "$tmp/live-$side.csv" 2>/dev/null
      "$b/cli/speechface" live --low-latency --input "$in" --out "$tmp/livell-$side.csv" 2>/dev/null
      "$b/tests/capi_frames" "$rate" <"$tmp/$utt-$rate.f32" >"$tmp/capi-$side.txt" 2>/dev/null
      "$b/tests/capi_frames" "$rate" --low-latency <"$tmp/$utt-$rate.f32" >"$tmp/capill-$side.txt" 2>/dev/null
      if [ -f "${!side}/js/dist/speechface.wasm" ]; then
        node --input-type=module -e "
          import fs from 'node:fs';
          const [repo, f32, rate, out] = process.argv.slice(1);
          const { Core, analyze } = await import(repo + '/js/src/core.js');
          const core = await Core.create(fs.readFileSync(repo + '/js/dist/speechface.wasm'));
          const b = fs.readFileSync(f32), x = new Float32Array(b.buffer, b.byteOffset, b.byteLength / 4);
          const rows = [];
          for (const [file, lowLatency] of [['stem-pooled.sfm', false], ['stem-pooled-20ms.sfm', true]]) {
            const m = core.loadModel(fs.readFileSync(repo + '/js/dist/' + file), file);
            for (const f of analyze(m, x, Number(rate), { lowLatency }))
              rows.push([lowLatency ? 'll' : 'default', f.index, ...f.points, ...Object.values(f.blendshapes), ...Object.values(f.visemes)].join(','));
          }
          fs.writeFileSync(out, rows.join('\n') + '\n');" "${!side}" "$tmp/$utt-$rate.f32" "$rate" "$tmp/wasm-$side.txt"
      fi
    done
    for k in synth live livell; do same "$utt $rate Hz $k" "$tmp/$k-old.csv" "$tmp/$k-new.csv"; done
    for k in capi capill; do same "$utt $rate Hz $k" "$tmp/$k-old.txt" "$tmp/$k-new.txt"; done
    [ -f "$tmp/wasm-new.txt" ] && [ -f "$tmp/wasm-old.txt" ] && same "$utt $rate Hz wasm (default + lowLatency)" "$tmp/wasm-old.txt" "$tmp/wasm-new.txt"
  done
done
exit $differ
