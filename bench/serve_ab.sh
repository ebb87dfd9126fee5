#!/usr/bin/env bash
# What each of serve's levers bought (issue 39), at 400 calls: bench_serve (48 kHz s16le, real time) on
#   A  the baseline revision's server (BASELINE_REV, built in a worktree; JSON frames, its only kind)
#   B  this tree's server, JSON frames          (A -> B: the loops, streams driven where audio arrives)
#   C  this tree's server, binary frames        (B -> C: the binary frames)
#   D  this tree's server, binary, --threads 1  (C -> D: one loop instead of two)
#   E  the baseline revision's server, binary frames (E -> C: the same settings, two builds)
# in the order A B C D D C B A (env ORDER: e.g. "E C C E", ABBA of the builds alone), so no build
# always runs first; each row with bench_live at the same load beside it (the engine alone: server
# CPU / engine CPU). Prints markdown rows; with E and C in the order, also C / E of the server's CPU and
# the round trip p99 (the mean of each one's runs).
#   bash bench/serve_ab.sh BASELINE_REV      env: N (default 400), SECS (default 30), ORDER
set -euo pipefail
cd "$(dirname "$0")/.."
REV="${1:?usage: bench/serve_ab.sh BASELINE_REV}"; N="${N:-400}"; SECS="${SECS:-30}"
B=./build/bench
SRC=bench/out/baseline-serve-src; BLD=bench/out/baseline-serve
git worktree remove --force "$SRC" 2>/dev/null || rm -rf "$SRC"
git worktree add --detach "$SRC" "$REV" >/dev/null 2>&1
trap 'git worktree remove --force "$SRC" >/dev/null 2>&1 || true' EXIT
cmake -S "$SRC" -B "$BLD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPEECHFACE_BENCH=OFF >/dev/null
cmake --build "$BLD" --target speechface >/dev/null
SHORT="$(git rev-parse --short "$REV")"
echo "| run | server | frames | streams | frames | frames dropped | audio blocks dropped | server p50 / p99 (ms) | round trip p50 / p99 (ms) | round trip p99 after 1 s (ms) | first frame p50 / max (ms) | server CPU (cores) | client CPU (cores) | server RSS (MB) | bench_live CPU (cores) | server / bench_live |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
runs=$(mktemp)
one() {  # RUN LABEL CLI FRAMES THREADS
  local line
  line=$($B/bench_serve --cli "$3" --streams "$N" --seconds "$SECS" --frames "$4" --threads "$5" --live $B/bench_live 2>/dev/null | tail -1)
  echo "$1 $line" >>"$runs"
  echo "| $1 | $2 | $4 $line"
}
A() { one A "baseline $SHORT" "$BLD/cli/speechface" json 2; }
Bj() { one B "this tree" build/cli/speechface json 2; }
C() { one C "this tree" build/cli/speechface binary 2; }
D() { one D "this tree, --threads 1" build/cli/speechface binary 1; }
E() { one E "baseline $SHORT" "$BLD/cli/speechface" binary 2; }
B() { Bj; }
for r in ${ORDER:-A B C D D C B A}; do $r; done
python3 - "$runs" "$SHORT" <<'PY2'
import sys
rows = {}
for line in open(sys.argv[1]):
    run, rest = line.split(" ", 1)
    c = [x.strip() for x in rest.strip().strip("|").split("|")]  # streams, frames, dropped, blocks, server, round trip, after 1 s, first, server CPU, ...
    rows.setdefault(run, []).append((float(c[8]), float(c[5].split("/")[1])))
if "E" in rows and "C" in rows:
    mean = lambda r, i: sum(x[i] for x in rows[r]) / len(rows[r])
    print("\n| C / E (this tree / %s, binary frames, --threads 2; mean of each one's runs) | server CPU | round trip p99 |" % sys.argv[2])
    print("|---|---|---|")
    print("| ratio | %.3f | %.3f |" % (mean("C", 0) / mean("E", 0), mean("C", 1) / mean("E", 1)))
PY2
rm -f "$runs"
