#!/usr/bin/env bash
# The accuracy experiments of docs/ACCURACY.md, each printed as a table (dev sets and held-out
# speakers only; the hidden texts decide elsewhere):
#   1. Eq. 5's energy term: beta x K (softmax size) on the per-speaker dev sets;
#   2. the same settings for unseen speakers (leave one speaker out);
#   3. the built-in model on the English and German fixtures, with and without the term;
#   4. other attempts (see docs/ACCURACY.md);
#   5. analysis settings; 6. the low-latency preset: the held triangle and a 20 ms window, per speaker,
#      unseen, and the built-in model's twin (the preset's model) on the seen speakers;
#   7. Eq. 5's per-LSF weights fitted across speakers: unseen, per speaker, the fit itself.
set -euo pipefail
cd "$(dirname "$0")/../.."
SF=./build/cli/speechface
DATA="${SPEECHFACE_DATA:-../shared/data}"
D="$DATA/stem-e2va"
OUT="${OUT:-/tmp/speechface-accuracy}"
mkdir -p "$OUT"
ap() { python3 -c "import json,sys; print('%.3f' % json.load(sys.stdin)['mean']['aperture'])"; }
for S in CXY DPM JJW; do $SF train --manifest "$D/$S-train.tsv" --out "$OUT/$S.sfm" 2>/dev/null; done

echo "### 1. Energy term: dev aperture r per speaker (per-speaker models, triangular smoother)"
echo "| beta | K | CXY | DPM | JJW | mean |"
echo "|---|---|---|---|---|---|"
for B in 0 0.1 0.25 0.5 1 2; do
  for K in 10 20 50 256; do
    row=""; sum=0
    for S in CXY DPM JJW; do
      v=$($SF eval --model "$OUT/$S.sfm" --manifest "$D/$S-dev.tsv" --energy-weight $B --max-candidates $K --json 2>/dev/null | ap)
      row="$row | $v"; sum=$(python3 -c "print($sum + $v)")
    done
    echo "| $B | $K$row | $(python3 -c "print('%.3f' % ($sum / 3))") |"
  done
done
echo
echo "### 2. Unseen speakers: leave one speaker out, aperture r (without section 7's fitted weights)"
echo "| beta | K | CXY | DPM | JJW | mean | mean UL |"
echo "|---|---|---|---|---|---|---|"
LOSO=()
for S in CXY DPM JJW; do LOSO+=(--manifest "$D/$S-train.tsv:$D/$S-dev.tsv"); done
for setting in "0 256" "0 20" "0.25 20" "0.5 20" "1 20"; do
  set -- $setting
  $SF eval --leave-one-speaker-out "${LOSO[@]}" --fit-weights off --energy-weight $1 --max-candidates $2 --json 2>/dev/null | python3 -c "
import json, sys
j = json.load(sys.stdin)
print('| $1 | $2 | ' + ' | '.join('%.3f' % h['aperture'] for h in j['held_out']) + ' | %.3f | %.3f |' % (j['mean']['aperture'], j['mean']['upper']))"
done
echo
echo "### 3. Cross-corpus, the built-in model: the paper's Eq. 5 (a = 1, beta 0, K 256), the default before section 7's fit (a = 1, beta 0.25, K 20) and the fitted built-in"
# The built-in model before Eq. 5's fitted weights (section 7) is 215e466's: a = 1, the paper's Eq. 5 with beta 0.
git show 215e466:models/builtin/stem-pooled.sfm > "$OUT/stem-pooled-before-fit.sfm"
echo "Paper's Eq. 5 (the model before the fit):"
python3 scripts/reproduce/cross_corpus.py "$SF" "$OUT/stem-pooled-before-fit.sfm" "$DATA" --energy-weight 0 --max-candidates 256
echo "Default, the model before the fit (215e466):"
python3 scripts/reproduce/cross_corpus.py "$SF" "$OUT/stem-pooled-before-fit.sfm" "$DATA"
echo "Default, the built-in model (its fitted weights):"
python3 scripts/reproduce/cross_corpus.py "$SF" models/builtin/stem-pooled.sfm "$DATA"
echo
# 4a (temporal continuity, --continuity-weight) and the mixed lengths of 4b (--segment-frames A,B) were
# experiments that lost; their code went in 0.3.0 (git log -S continuity_weight), their tables stay in
# docs/ACCURACY.md section 4.
echo "### 4b. Segment lengths (train --segment-frames S), dev aperture r"
echo "| segments | CXY | DPM | JJW | mean |"
echo "|---|---|---|---|---|"
for SEG in 3 5 10 15; do
  row=""; sum=0
  for S in CXY DPM JJW; do
    $SF train --manifest "$D/$S-train.tsv" --segment-frames $SEG --out "$OUT/$S-seg.sfm" 2>/dev/null
    v=$($SF eval --model "$OUT/$S-seg.sfm" --manifest "$D/$S-dev.tsv" --json 2>/dev/null | ap)
    row="$row | $v"; sum=$(python3 -c "print($sum + $v)")
  done
  echo "| $SEG$row | $(python3 -c "print('%.3f' % ($sum / 3))") |"
done
echo
echo "### 5. Analysis settings: LPC order and window (per-speaker models, defaults otherwise), dev aperture r"
echo "| LPC order / window | CXY | DPM | JJW | mean |"
echo "|---|---|---|---|---|"
for setting in "20 30" "16 25" "16 30" "24 30"; do
  set -- $setting
  row=""; sum=0
  for S in CXY DPM JJW; do
    $SF train --manifest "$D/$S-train.tsv" --lpc-order $1 --window-ms $2 --out "$OUT/$S-lpc.sfm" 2>/dev/null
    v=$($SF eval --model "$OUT/$S-lpc.sfm" --manifest "$D/$S-dev.tsv" --json 2>/dev/null | ap)
    row="$row | $v"; sum=$(python3 -c "print($sum + $v)")
  done
  echo "| $1 / $2 ms$row | $(python3 -c "print('%.3f' % ($sum / 3))") |"
done
echo
echo "### 6. Low latency: the held triangle and a 20 ms window, dev aperture r (change from the default in brackets)"
LOW_LATENCY_SETTINGS=("30 causal-triangular 100" "30 causal-triangular 66.6" "30 held-triangular 100" "20 causal-triangular 100" "20 held-triangular 100" "25 held-triangular 100")
for W in 20 25 30; do for S in CXY DPM JJW; do
  $SF train --manifest "$D/$S-train.tsv" --window-ms $W --out "$OUT/$S-w$W.sfm" 2>/dev/null
done; done
low_latency_table() {  # per-speaker | unseen
  echo "| window | smoother | delay | CXY | DPM | JJW | mean | worst change |"
  echo "|---|---|---|---|---|---|---|---|"
  : > "$OUT/low-latency-$1.txt"
  for setting in "${LOW_LATENCY_SETTINGS[@]}"; do
    set -- "$1" $setting
    if [ "$1" = per-speaker ]; then
      for S in CXY DPM JJW; do
        $SF eval --model "$OUT/$S-w$2.sfm" --manifest "$D/$S-dev.tsv" --smoother $3 --smoother-ms $4 --json 2>/dev/null | ap
      done | paste -sd' '
    else
      $SF eval --leave-one-speaker-out "${LOSO[@]}" --fit-weights off --window-ms $2 --smoother $3 --smoother-ms $4 --json 2>/dev/null |
        python3 -c "import json,sys; print(' '.join('%.3f' % h['aperture'] for h in json.load(sys.stdin)['held_out']))"
    fi | sed "s/^/$2 $3 $4 /" >> "$OUT/low-latency-$1.txt"
  done
  python3 - "$OUT/low-latency-$1.txt" <<'PY'
import sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
base = [float(v) for v in rows[0][3:]]
for w, sm, ms, *vals in rows:
    v = [float(x) for x in vals]
    delay = {"causal-triangular": {"100": 2, "66.6": 1}[ms], "held-triangular": 1}[sm]
    d = [a - b for a, b in zip(v, base)]
    cells = " | ".join("%.3f (%+.3f)" % (a, x) for a, x in zip(v, d))
    print("| %s ms | %s %s ms | %d frames | %s | %.3f (%+.3f) | %+.3f |" % (w, sm, ms, delay, cells, sum(v) / 3, sum(d) / 3, min(d)))
PY
}
echo "Per-speaker models:"
low_latency_table per-speaker
echo
echo "Unseen speakers (leave one speaker out, each model trained at the row's window; without section 7's fit):"
low_latency_table unseen
echo
echo "The built-in model and its twin on each speaker's dev texts (seen speakers):"
echo "| model | smoother | CXY | DPM | JJW | mean |"
echo "|---|---|---|---|---|---|"
for setting in "stem-pooled.sfm causal-triangular" "stem-pooled-20ms.sfm held-triangular"; do
  set -- $setting
  row=""; sum=0
  for S in CXY DPM JJW; do
    v=$($SF eval --model models/builtin/$1 --manifest "$D/$S-dev.tsv" --smoother $2 --json 2>/dev/null | ap)
    row="$row | $v"; sum=$(python3 -c "print($sum + $v)")
  done
  echo "| $1 | $2$row | $(python3 -c "print('%.3f' % ($sum / 3))") |"
done
echo
echo "### 7. Eq. 5's per-LSF weights and beta fitted across speakers (train --fit-weights), dev aperture r"
echo "Unseen speakers (leave one speaker out; the weights fitted inside each fold on its two training speakers):"
echo "| weights | CXY | DPM | JJW | mean | paired change (mean, worst) |"
echo "|---|---|---|---|---|---|"
: > "$OUT/fit-unseen.txt"
for FW in off full shrink=0.5; do
  $SF eval --leave-one-speaker-out "${LOSO[@]}" --fit-weights $FW --json 2>/dev/null |
    python3 -c "import json,sys; print('$FW ' + ' '.join('%.4f' % h['aperture'] for h in json.load(sys.stdin)['held_out']))" >> "$OUT/fit-unseen.txt"
done
fit_table() {
  python3 - "$1" <<'PY'
import sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
base = [float(v) for v in rows[0][1:]]
for name, *vals in rows:
    v = [float(x) for x in vals]; d = [a - b for a, b in zip(v, base)]
    print("| %s | %s | %.3f | %+.3f, %+.3f |" % (name, " | ".join("%.3f" % x for x in v), sum(v) / len(v), sum(d) / len(d), min(d)))
PY
}
fit_table "$OUT/fit-unseen.txt"
echo
echo "The low-latency preset with the fit, unseen speakers (the held triangle; 30 and 20 ms windows):"
echo "| setting | CXY | DPM | JJW | mean | paired change from the fitted default (mean, worst) |"
echo "|---|---|---|---|---|---|"
grep "^full " "$OUT/fit-unseen.txt" | sed 's/^full/default,fitted/' > "$OUT/fit-ll.txt"
for W in 30 20; do
  $SF eval --leave-one-speaker-out "${LOSO[@]}" --fit-weights full --window-ms $W --smoother held-triangular --json 2>/dev/null |
    python3 -c "import json,sys; print('held,${W}ms,fitted ' + ' '.join('%.4f' % h['aperture'] for h in json.load(sys.stdin)['held_out']))" >> "$OUT/fit-ll.txt"
done
fit_table "$OUT/fit-ll.txt"
echo
echo "Per-speaker models (one speaker: no fit, a = 1, the default), and with the pooled fit's weights applied:"
echo "| weights | CXY | DPM | JJW | mean | paired change (mean, worst) |"
echo "|---|---|---|---|---|---|"
POOLED=()
for S in CXY DPM JJW; do POOLED+=(--manifest "$D/$S-train.tsv"); done
: > "$OUT/fit-train.log"
for FW in full shrink=0.5; do $SF train "${POOLED[@]}" --fit-weights $FW --out "$OUT/pooled-fit-$FW.sfm" 2>> "$OUT/fit-train.log"; done
: > "$OUT/fit-speaker.txt"
for FW in off full shrink=0.5; do
  row="$FW"
  for S in CXY DPM JJW; do
    if [ $FW = off ]; then m="$OUT/$S.sfm"; else
      m="$OUT/$S-fit-$FW.sfm"; $SF train --manifest "$D/$S-train.tsv" --weights-from "$OUT/pooled-fit-$FW.sfm" --out "$m" 2>/dev/null; fi
    row="$row $($SF eval --model "$m" --manifest "$D/$S-dev.tsv" --json 2>/dev/null | python3 -c "import json,sys; print('%.4f' % json.load(sys.stdin)['mean']['aperture'])")"
  done
  echo "$row" >> "$OUT/fit-speaker.txt"
done
fit_table "$OUT/fit-speaker.txt"
echo
echo "The fit on the three speakers' training texts (the built-in model's corpus; segments of 5 frames here):"
grep "Eq. 5 weights fitted" "$OUT/fit-train.log" | sed 's/^train: /- /'
