#!/usr/bin/env bash
# Section-6 results: per speaker (train -> dev, text-free) for every smoother, the pooled model,
# and the text-assisted path on the labelled fixtures. Prints markdown tables.
set -euo pipefail
cd "$(dirname "$0")/../.."
SF=./build/cli/speechface
DATA="${SPEECHFACE_DATA:-../shared/data}"
OUT="${OUT:-/tmp/speechface-results}"
mkdir -p "$OUT"
col() { python3 -c "import json,sys; m=json.load(sys.stdin)['mean']; print(' | '.join('%.3f' % m[k] if m[k] is not None else 'nan' for k in ('lower','upper','aperture','whole')))"; }

echo "### Per-speaker models (train on <SPK>-train, dev, text-free)"
echo "| speaker | smoother | LL | UL | AP | whole |"
echo "|---|---|---|---|---|---|"
for S in CXY DPM JJW; do
  $SF train --manifest "$DATA/stem-e2va/$S-train.tsv" --out "$OUT/$S.sfm" 2>/dev/null
  for SM in triangular spline causal-triangular none; do
    echo "| $S | $SM | $($SF eval --model "$OUT/$S.sfm" --manifest "$DATA/stem-e2va/$S-dev.tsv" --smoother $SM --json 2>/dev/null | col) |"
  done
done
echo
echo "### Avatar controls (per-speaker models, dev, text-free, triangular): r with the true lip aperture"
echo "| speaker | synthesized aperture | jawOpen | viseme aa (VRM0 A) |"
echo "|---|---|---|---|"
for S in CXY DPM JJW; do
  echo "| $S | $($SF eval --model "$OUT/$S.sfm" --manifest "$DATA/stem-e2va/$S-dev.tsv" --json 2>/dev/null | \
    python3 -c "import json,sys; m=json.load(sys.stdin)['mean']; print(' | '.join('%.3f' % m[k] for k in ('aperture','jaw_open','viseme_aa')))") |"
done
echo
echo "### Pooled model (three speakers' train sets, per-utterance mean pose removed)"
echo "| speaker | smoother | LL | UL | AP | whole |"
echo "|---|---|---|---|---|---|"
$SF train --manifest "$DATA/stem-e2va/CXY-train.tsv" --manifest "$DATA/stem-e2va/DPM-train.tsv" \
  --manifest "$DATA/stem-e2va/JJW-train.tsv" --out "$OUT/pooled.sfm" 2>/dev/null
for S in CXY DPM JJW; do
  echo "| $S | triangular | $($SF eval --model "$OUT/pooled.sfm" --manifest "$DATA/stem-e2va/$S-dev.tsv" --json 2>/dev/null | col) |"
done
$SF train --manifest "$DATA/stem-e2va/CXY-train.tsv" --manifest "$DATA/stem-e2va/DPM-train.tsv" \
  --manifest "$DATA/stem-e2va/JJW-train.tsv" --normalise none --out "$OUT/pooled-raw.sfm" 2>/dev/null
for S in CXY DPM JJW; do
  echo "| $S (no normalisation) | triangular | $($SF eval --model "$OUT/pooled-raw.sfm" --manifest "$DATA/stem-e2va/$S-dev.tsv" --json 2>/dev/null | col) |"
done
echo
echo "### Labelled fixtures (trained and evaluated on the same tiny set: a working-path check, not accuracy)"
echo "| set | mode | LL | UL | AP | whole |"
echo "|---|---|---|---|---|---|"
for SET in hprc emu mocha xrmb; do
  MAN="$DATA/fixtures/$SET/manifest.tsv"; [ "$SET" = hprc ] && MAN="$DATA/fixtures/hprc/labelled.tsv"
  $SF train --manifest "$MAN" --out "$OUT/$SET.sfm" 2>/dev/null
  for MODE in --no-text --text; do
    echo "| $SET | ${MODE#--} | $($SF eval --model "$OUT/$SET.sfm" --manifest "$MAN" $MODE --json 2>/dev/null | col) |"
  done
done
echo
echo "### Unseen speakers: leave one speaker out (train on the other two speakers' train sets, evaluate the third's dev set)"
echo "| held-out speaker | LL | UL | AP | whole |"
echo "|---|---|---|---|---|"
LOSO=()
for S in CXY DPM JJW; do LOSO+=(--manifest "$DATA/stem-e2va/$S-train.tsv:$DATA/stem-e2va/$S-dev.tsv"); done
$SF eval --leave-one-speaker-out "${LOSO[@]}" --json 2>/dev/null | python3 -c "
import json, sys
j = json.load(sys.stdin)
f = lambda v: '%.3f' % v if v is not None else 'nan'
for h in j['held_out']:
    print('| %s | %s |' % (h['manifest'].split('/')[-1].split('-')[0], ' | '.join(f(h[k]) for k in ('lower', 'upper', 'aperture', 'whole'))))
m = j['mean']
print('| mean | %s |' % ' | '.join(f(m[k]) for k in ('lower', 'upper', 'aperture', 'whole')))"
echo
echo "### Cross-corpus: the built-in model (Mandarin) on the English and German fixtures (tiny: a report, not a target)"
python3 scripts/reproduce/cross_corpus.py "$SF" models/builtin/stem-pooled.sfm "$DATA"
