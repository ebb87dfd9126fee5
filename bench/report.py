#!/usr/bin/env python3
"""bench/run.sh's report: raw outputs in OUT -> DEST/RESULTS.md and DEST/*.svg (no third-party modules)."""
import json, os, re, sys

out, dest = sys.argv[1], sys.argv[2]


def kv_lines(path):
    rows = []
    if os.path.exists(path):
        for line in open(path):
            d = dict(re.findall(r"(\w+)=(\S+)", line))
            if d:
                rows.append(d)
    return rows


def svg_plot(path, title, xlabel, ylabel, series, logx=False, logy=False):
    """series: [(name, [(x, y), ...])]; a plain line chart with markers."""
    import math
    W, H, L, R, T, B = 640, 400, 70, 180, 40, 50
    pts = [p for _, s in series for p in s]
    if not pts:
        return
    fx = (lambda v: math.log10(v)) if logx else (lambda v: v)
    fy = (lambda v: math.log10(v)) if logy else (lambda v: v)
    xs, ys = [fx(p[0]) for p in pts], [fy(p[1]) for p in pts]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    if x1 == x0: x1 += 1
    if y1 == y0: y1 += 1
    pad = (y1 - y0) * 0.08; y0 -= pad; y1 += pad
    X = lambda v: L + (fx(v) - x0) / (x1 - x0) * (W - L - R)
    Y = lambda v: H - B - (fy(v) - y0) / (y1 - y0) * (H - T - B)
    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
    s = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
         f'<rect width="{W}" height="{H}" fill="white"/>',
         f'<text x="{W/2}" y="20" text-anchor="middle" font-size="14">{title}</text>',
         f'<line x1="{L}" y1="{H-B}" x2="{W-R}" y2="{H-B}" stroke="black"/>',
         f'<line x1="{L}" y1="{T}" x2="{L}" y2="{H-B}" stroke="black"/>',
         f'<text x="{(L+W-R)/2}" y="{H-12}" text-anchor="middle">{xlabel}</text>',
         f'<text x="16" y="{(T+H-B)/2}" text-anchor="middle" transform="rotate(-90 16 {(T+H-B)/2})">{ylabel}</text>']
    for i in range(5):  # ticks
        xv = x0 + (x1 - x0) * i / 4; yv = y0 + (y1 - y0) * i / 4
        xl = 10 ** xv if logx else xv; yl = 10 ** yv if logy else yv
        s.append(f'<text x="{L + (xv-x0)/(x1-x0)*(W-L-R)}" y="{H-B+16}" text-anchor="middle">{xl:.3g}</text>')
        s.append(f'<text x="{L-6}" y="{H-B-(yv-y0)/(y1-y0)*(H-T-B)+4}" text-anchor="end">{yl:.3g}</text>')
    for i, (name, pts) in enumerate(series):
        c = colors[i % len(colors)]
        pts = sorted(pts)
        if len(pts) > 1:
            s.append('<polyline fill="none" stroke="%s" stroke-width="1.5" points="%s"/>' % (c, " ".join(f"{X(x):.1f},{Y(y):.1f}" for x, y in pts)))
        for x, y in pts:
            s.append(f'<circle cx="{X(x):.1f}" cy="{Y(y):.1f}" r="3" fill="{c}"/>')
        s.append(f'<rect x="{W-R+10}" y="{T+18*i}" width="10" height="10" fill="{c}"/><text x="{W-R+26}" y="{T+18*i+9}">{name}</text>')
    s.append("</svg>")
    open(path, "w").write("\n".join(s))


md = ["# speechface benchmarks", "", "Written by `bash bench/run.sh` (raw outputs in `bench/out/`). Benchmarks never gate tests.", ""]
machine = open(os.path.join(out, "machine.txt")).read().strip().splitlines() if os.path.exists(os.path.join(out, "machine.txt")) else []
md += ["## Machine", ""] + [f"- {l}" for l in machine] + [""]

# ---- kernels and weighter vs floor
kj = os.path.join(out, "kernels.json")
bench = {}
if os.path.exists(kj):
    for b in json.load(open(kj))["benchmarks"]:
        if b.get("run_type") == "aggregate":  # repetitions (bench/run.sh): their median
            if b.get("aggregate_name") == "median": bench[b["run_name"]] = b
        else:
            bench[b["name"]] = b
reps = max([b.get("repetitions", 1) for b in bench.values()] or [1])
timing = (f"Each figure is the median of {reps} repetitions, run in random order across the benchmarks." if reps > 1
          else "One run of each.")
def ns(b):
    f = {"ns": 1, "us": 1e3, "ms": 1e6, "s": 1e9}[b["time_unit"]]
    return b["real_time"] * f
md += ["## 1. Weighter against the floor", "",
       "Per frame, text-free, over the whole codebook. Floor: one plain read of the codebook's bytes (LSF + PC vectors, fp32),",
       "vectorised. K=256 floor: every codeword's LSFs plus 256 PC rows (what an exhaustive Eq. 5 pass must read).",
       "Default: K = 20 with the exact bounded search (k-d ordered codebook, group bounding boxes and 8-bit cell bounds of",
       "blocks and codewords, best-first from the previous frame's nearest with the 20 nearest so far in a heap; the same",
       "candidates and output as computing every distance, tested), the queries consecutive real frames. 'blocks searched':",
       "the share whose Eq. 5 pass began.",
       "K=20 full: every distance (`bounded_search = false`). K=256: the same bounded search (up to K = 256; past 64 the",
       "keys within the 256th so far are buffered and cut to the 256 nearest a few times a frame, not kept in a heap) +",
       "Eq. 6-8 over the 256 in codeword order. Whole softmax: Eq. 6-8 over",
       "every codeword within the exact 40-nat bound. Plain: `models::reference_weigh`, a double-precision transcription of",
       "Eq. 5-8. Codebooks are real LSF frames of STEM-E2VA (jittered repeats past the frames there are).", timing, "",
       "| codewords | order | bytes | floor us | K=256 floor us | default (K=20) us | blocks searched | K=20 full us | K=256 us | whole softmax us | plain us | default / K=256 floor | default / K=20 full | K=256 / K=256 floor |",
       "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
sizes, floor_pts, opt_pts, whole_pts, default_floor_pts, def_pts = [], {}, {}, {}, {}, {}
for name, b in bench.items():
    m = re.match(r"BM_Floor/(\d+)/(\d+)$", name)
    if m: sizes.append((int(m.group(2)), int(m.group(1))))
for order, n in sorted(sizes):
    key = f"{n}/{order}"
    fl = bench.get(f"BM_Floor/{key}"); op = bench.get(f"BM_WeighterOptimised/{key}")
    wh = bench.get(f"BM_WeighterWholeSoftmax/{key}"); pl = bench.get(f"BM_WeighterPlain/{key}/iterations:20")
    de = bench.get(f"BM_WeighterDefault/{key}"); df = bench.get(f"BM_WeighterDefaultFull/{key}")
    if not (fl and op and de and df): continue
    f_us, o_us, d_us, df_us = ns(fl) / 1e3, ns(op) / 1e3, ns(de) / 1e3, ns(df) / 1e3
    w_us = ns(wh) / 1e3 if wh else float("nan"); p_us = ns(pl) / 1e3 if pl else float("nan")
    fd = bench.get(f"BM_FloorDefault/{key}")
    fd_us = ns(fd) / 1e3 if fd else float("nan")
    share = de.get("blocks_searched_share", float("nan"))
    md.append(f"| {n} | {order} | {int(fl['codebook_bytes'])} | {f_us:.1f} | {fd_us:.1f} | {d_us:.1f} | {100*share:.0f} % | {df_us:.1f} | {o_us:.1f} | {w_us:.1f} | {p_us:.0f} | {d_us/fd_us:.2f} | {d_us/df_us:.2f} | {o_us/fd_us:.2f} |")
    if order == 20:
        default_floor_pts[n] = fd_us; def_pts[n] = d_us
        floor_pts[n] = f_us; opt_pts[n] = o_us; whole_pts[n] = w_us
svg_plot(os.path.join(dest, "weighter-vs-floor.svg"), "Weighter per frame vs the read floor (order 20)", "codewords", "us per frame",
         [("read floor", list(floor_pts.items())), ("default (K=20, bounded)", list(def_pts.items())), ("K=256", list(opt_pts.items())),
          ("whole softmax", [(k, v) for k, v in whole_pts.items() if v == v])], logx=True, logy=True)
md += ["", "![weighter vs floor](weighter-vs-floor.svg)", ""]
batched = [(int(m.group(1)), b) for name, b in bench.items() for m in [re.match(r"BM_WeighterBatched(\d+)/16384/20$", name)] if m]
if batched:
    one = next((ns(b) for f, b in batched if f == 1), float("nan"))
    md += ["### 1b. Shared passes at K = 256 searched in full (the kernel models::WeighterBatch; no live owner batches since the bounded search)", "",
           "With the bounded search off (`bounded_search = false`; the K = 256 default is the bounded search, each frame alone:",
           "K=256 in section 1), streams (weighters sharing one scratch, as one thread's streams do) weigh one frame each; with more than one frame per",
           "pass they go through `models::WeighterBatch`: one Eq. 5 pass over the codebook, tile by tile (24 KB tiles, in L1",
           "while every frame of the batch reads them), then each frame's selection and softmax as alone. 16k codewords,",
           "order 20; the same results bit for bit (tests `WeighterBatch.EqualsOneByOne`).", timing, "",
           "| frames per pass | us per frame | against one at a time |", "|---|---|---|"]
    for f, b in sorted(batched):
        md.append(f"| {f} | {ns(b) / f / 1e3:.1f} | {ns(b) / f / one:.2f} |")
    md.append("")

md += ["## 2. Kernels per frame (order 20, 30 ms window, 14 PCs, 7 points)", "", timing, "", "| kernel | ns per frame |", "|---|---|"]
for name, label in [("BM_LpcAutocorrLevinson", "autocorrelation + Levinson-Durbin (LPC)"), ("BM_LpcToLsf", "LPC -> LSF"),
                    ("BM_AnalyzeFrame", "whole analysis (pre-emphasis, window, LPC, LSF, energy)"),
                    ("BM_WeighterDefault/16384/20", "weighter, 16k codewords, default K = 20 (bounded search, gamma search)"),
                    ("BM_WeighterOptimised/16384/20", "weighter, 16k codewords, K = 256 (with gamma search)"),
                    ("BM_CausalTriangularPush", "causal triangular smoother (100 ms)"), ("BM_PointRebuild", "point rebuild from PCs"),
                    ("BM_JsonFrame", "one frame's JSON message (`serve`, the JSONL sink)"),
                    ("BM_CsvRow", "one row of `synth`'s CSV (14 PCs, 7 points x 3)")]:
    if name in bench: md.append(f"| {label} | {ns(bench[name]):.0f} |")
md.append("")

# ---- offline
off = kv_lines(os.path.join(out, "offline.txt"))
md += ["## 3. Offline throughput (analysis + synthesis of the dev set in memory, one thread, best of 3)", "",
       "| speaker | codewords | softmax candidates | audio s | CPU s | x real time | us per frame |", "|---|---|---|---|---|---|---|"]
for r in off:
    if r.get("mode") == "throughput":
        k = r["candidates"]; k = "whole codebook" if k == "0" else k
        md.append(f"| {r['speaker']} | {r['codewords']} | {k} | {r['audio_s']} | {r['cpu_s']} | {r['x_realtime']} | {r['us_per_frame']} |")
md.append("")

# ---- live scale
live_all = kv_lines(os.path.join(out, "live.txt"))
live = [r for r in live_all if "ab" not in r and "batch_ab" not in r]  # the sweep; ab= lines: section 4b
md += ["## 4. Live scale (one process, 2 worker threads, one model shared read-only)", "",
       "Each stream an `engine::QueuedStream` (the C API's: a block queue before a Stream), stream i on worker i mod 2.",
       "A feeder thread plays real speech into every stream in real time (16 ms blocks per stream). Service",
       "latency: arrival of the block that completed a frame -> the sink took it (compute + queueing): p99 over every frame of",
       "every stream, and the worst single stream's p99 (the p99.9-and-beyond tail of the whole).",
       "Arrivals: 'in step' = every stream's block in the same instant (the worst case); '16 phases' = 16 groups a",
       "sixteenth of a block apart (independent microphones or calls).",
       "", "| input Hz | softmax K | arrivals | streams | frames | audio drops | frame drops | service p50 ms | service p99 ms (all frames) | service p99 ms (worst stream) | CPU cores | CPU per stream % | RSS MB |",
       "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
def arrivals(r):
    a = "in step" if r.get("phases", "1") == "1" else f"{r['phases']} phases"
    return a if r.get("rate", "16000") == "16000" else f"{a}, {int(r['rate']) / 1000:g} kHz"
scale = {}
for r in live:
    if r.get("mode") == "scale":
        md.append(f"| {r.get('rate', '16000')} | {r['candidates']} | {arrivals(r).split(', ')[0]} | {r['streams']} | {r['frames']} | {r['audio_drops']} | {r['frame_drops']} | {r['service_p50_ms']} | "
                  f"{r.get('service_p99_all_ms', '-')} | {r['service_p99_worst_ms']} | {r['cpu_cores']} | {r['cpu_per_stream_pct']} | {r['rss_mb']} |")
        scale.setdefault(f"K={r['candidates']}" + ("" if arrivals(r) == "in step" else ", " + arrivals(r)), []).append((int(r["streams"]), max(0.01, float(r.get("service_p99_all_ms", r["service_p99_worst_ms"])))))
svg_plot(os.path.join(dest, "live-scale.svg"), "Live streams on 2 cores: p99 service latency (all frames)", "streams", "p99 ms",
         list(scale.items()), logy=True)
def sustained_by(field):
    out = {}
    for r in live:
        if r.get("mode") == "scale" and r["audio_drops"] == "0" and r["frame_drops"] == "0" and float(r.get(field, "inf")) < 20:
            key = r["candidates"] if arrivals(r) == "in step" else r["candidates"] + ", " + arrivals(r)
            out[key] = max(out.get(key, 0), int(r["streams"]))
    return out
sustained = sustained_by("service_p99_all_ms")
sustained_worst = sustained_by("service_p99_worst_ms")
md += ["", "Sustained with zero drops and p99 service latency (all frames) under 20 ms: " +
       ", ".join(f"K={k}: {v} streams" for k, v in sorted(sustained.items())) +
       ". With the worst single stream's p99 under 20 ms instead: " +
       ", ".join(f"K={k}: {v}" for k, v in sorted(sustained_worst.items())) + ".", "", "![live scale](live-scale.svg)", ""]
ab = [r for r in live_all if "ab" in r]
if ab:
    rev = next((r["rev"] for r in ab if "rev" in r), "?")
    md += ["### 4b. Before and after, side by side in this run", "",
           f"bench_live of revision {rev} (baseline) and of this tree (current) at the same points, in the order baseline, current,",
           "current, baseline at each (ABBA: neither build always runs first), rows in the order they ran.", "",
           "| softmax K | streams | build | audio drops | frame drops | service p99 ms (all frames) | service p99 ms (worst stream) | CPU cores | RSS MB |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in ab:
        md.append(f"| {r['candidates']} | {r['streams']} | {r['ab']}{' (' + r['rev'] + ')' if 'rev' in r else ''} | {r['audio_drops']} | {r['frame_drops']} | "
                  f"{r.get('service_p99_all_ms', '-')} | {r['service_p99_worst_ms']} | {r['cpu_cores']} | {r['rss_mb']} |")
    # current / baseline at each point: the mean of its two runs each (ABBA), CPU and service p99
    points = sorted({(int(r["candidates"]), int(r["streams"])) for r in ab})
    md += ["", "Current / baseline at each point (the mean of each build's two runs):", "",
           "| softmax K | streams | CPU cores, current / baseline | service p99 (all frames), current / baseline |", "|---|---|---|---|"]
    for k, n in points:
        def mean(side, field):
            v = [float(r[field]) for r in ab if r["ab"] == side and int(r["candidates"]) == k and int(r["streams"]) == n and field in r]
            return sum(v) / len(v) if v else float("nan")
        cpu = mean("current", "cpu_cores") / mean("baseline", "cpu_cores")
        p99 = mean("current", "service_p99_all_ms") / mean("baseline", "service_p99_all_ms")
        md.append(f"| {k} | {n} | {cpu:.3f} | {p99:.3f} |")
    md.append("")
# bench/live_ab.sh's last run: the same ABBA at chosen points, later than the run above
lab_runs, lab_meta = os.path.join(out, "live-ab", "runs.txt"), os.path.join(out, "live-ab", "meta.txt")
if os.path.exists(lab_runs) and os.path.exists(lab_meta):
    meta = dict(re.findall(r"(\w+)=(\S+)", open(lab_meta).read()))
    lab = []
    for line in open(lab_runs):
        side, rest = line.split(" ", 1)
        d = dict(re.findall(r"(\w+)=(\S+)", rest)); d["side"] = side; lab.append(d)
    md += [f"**bench/live_ab.sh {meta['rev']}**: {meta['current']} (current) beside {meta['rev']} (baseline), "
           f"ABBA, {meta['seconds']} s a run, after the rows above (`LIVE_AB_SECONDS={meta['seconds']} bash bench/live_ab.sh {meta['rev']} ...`):", "",
           "| input Hz | softmax K | streams | build | audio drops | service p99 ms (all frames) | service p99 ms (worst stream) | newest sample to emit p50 ms | CPU cores |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in lab:
        md.append(f"| {r.get('rate', '16000')} | {r['candidates']} | {r['streams']} | {r['side']} | {r['audio_drops']} | {r['service_p99_all_ms']} | "
                  f"{r['service_p99_worst_ms']} | {r['latency_p50_ms']} | {r['cpu_cores']} |")
    md += ["", "| input Hz | softmax K | streams | CPU cores, current / baseline | service p99 (all frames), current / baseline | audio drops (current, baseline) |",
           "|---|---|---|---|---|---|"]
    for rate, k, n in sorted({(int(r.get("rate", 16000)), int(r["candidates"]), int(r["streams"])) for r in lab}):
        sel = lambda s: [r for r in lab if r["side"] == s and int(r.get("rate", 16000)) == rate and int(r["candidates"]) == k and int(r["streams"]) == n]
        mean = lambda s, f: sum(float(r[f]) for r in sel(s)) / len(sel(s))
        drops = lambda s: sum(int(r["audio_drops"]) for r in sel(s))
        md.append(f"| {rate} | {k} | {n} | {mean('current', 'cpu_cores') / mean('baseline', 'cpu_cores'):.3f} | "
                  f"{mean('current', 'service_p99_all_ms') / mean('baseline', 'service_p99_all_ms'):.3f} | {drops('current')}, {drops('baseline')} |")
    md.append("")
# ---- latency through JACK
jack = [l for l in open(os.path.join(out, "jack.txt"))] if os.path.exists(os.path.join(out, "jack.txt")) else []
md += ["## 5. Capture-to-emit through JACK (dummy backend, 16 kHz, PortAudio, 20 s of speech)", "",
       "Capture-to-emit: capture of the audio at the pose's own time -> the sink took the frame (what an avatar shows late).", "",
       "| setting | JACK period | live flags | budget ms | p50 ms | p99 ms | max ms | p99 - budget ms | drops |", "|---|---|---|---|---|---|---|---|---|"]
for l in jack:
    d = dict(re.findall(r"(\w+)=(\S+)", l))
    bud = re.search(r"latency budget ([\d.]+) ms", l); lat = re.search(r"\(pose audio\) p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms", l)
    drops = re.search(r"drops: audio queue (\d+) blocks, frame queue (\d+) frames", l)
    if bud and lat:
        flags = d.get("flags") or f"--block={d.get('block')} --smoother-ms={d.get('triangle_ms')}"  # runs before 0.4.0
        md.append(f"| {d['setting']} | {d['period']} | `{flags}` | {bud.group(1)} | {lat.group(1)} | {lat.group(2)} | "
                  f"{lat.group(3)} | {float(lat.group(2)) - float(bud.group(1)):+.1f} | {drops.group(1)}+{drops.group(2)} |")
    else:
        md.append(f"| {d.get('setting', '?')} | (no measurement: see bench/out/live-{d.get('setting', '')}.log) |")
md.append("")

# ---- latency measured from outside (bench/latency.sh)
lat_rows = [json.loads(l) for l in open(os.path.join(out, "latency.jsonl"))] if os.path.exists(os.path.join(out, "latency.jsonl")) else []
if lat_rows:
    md += ["## 5b. Latency measured from outside (`speechface latency`, bench/latency.sh)", "",
           "Tone bursts (100 per run, 0.4-0.8 s apart) played by a JACK client into the port the engine captures, each onset",
           "noted in the JACK clock; latency = emit time of the pose at the onset (pose-centre rule, io/loopback.h) minus the",
           "onset. JACK dummy server of the command's own (`--jack-dummy`), built-in model. The emulated microphone reports",
           "one period of capture latency, as a JACK capture port does, so the period is inside the measured figure.", "",
           "| rate | JACK period | backend | setting | block | budget ms | outside p50 ms | p99 ms | max ms | p99 - budget ms | engine's own p99 ms | detected | capture stamps | xruns JACK / device |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in lat_rows:
        setting = "low-latency" if r.get("low_latency") else "default"
        if "error" in r:
            md.append(f"| {r['rate_hz']} | {r['period_frames']} | {r['backend']} | {setting} | (failed: {r['error']}) |")
            continue
        md.append(f"| {r['rate_hz']} | {r['period_frames']} | {r['backend']} | {setting} | {r['block_frames']} | {r['budget_ms']:.1f} | "
                  f"{r['p50_ms']:.1f} | {r['p99_ms']:.1f} | {r['max_ms']:.1f} | {r['p99_ms'] - r['budget_ms']:+.1f} | {r['engine_p99_ms']:.1f} | "
                  f"{r['detected']}/{r['bursts']} | {r['capture_stamps']} | {r['xruns_jack']} / {r['xruns_device']} |")
    md += ["", "Where measured and budget differ, and why:",
           "- **The JACK period.** Audio reaches the engine a whole period at a time; the budget's device term is the larger of",
           "  the block and the period (PortAudio reports 0 input latency on JACK; RtAudio reports the period and opens its buffer",
           "  at the period). So `--low-latency` (64-frame blocks) only gets its budget when the server's period is 64 or less.",
           "- **RtAudio** is one period later than PortAudio at the same period, measured; its budget carries its reported",
           "  stream latency, and its capture stamps are callback arrivals (RtAudio gives no per-buffer ADC time), so its own",
           "  figure misses what the outside one sees.",
           "- **Scheduling.** jackd runs with `--no-realtime` here (no RT privileges in this VM): at periods of 64 and 128 frames",
           "  at 48 kHz the server misses deadlines (the xrun columns), and every xrun is a late frame in the max and p99 columns.",
           "  On a machine with RT scheduling those periods are routine.",
           "- **Within one frame.** Frames are emitted at 60 Hz; a burst's latency varies with where its onset falls in the",
           "  16.7 ms frame grid and the block grid, which is the spread between p50 and p99 where nothing else intervenes.",
           ""]
    rep_path = os.path.join(out, "latency-repeat.jsonl")  # bash bench/latency.sh repeat ...: one point, N runs
    rep = [json.loads(l) for l in open(rep_path)] if os.path.exists(rep_path) else []
    if rep:
        r0 = rep[0]
        setting = "low-latency" if r0.get("low_latency") else "default"
        md += [f"One point run {len(rep)} times more (`bash bench/latency.sh repeat {r0['rate_hz']} {r0['period_frames']} {r0['backend']} {setting} {len(rep)}`):", "",
               "| run | budget ms | outside p50 ms | p99 ms | max ms | the four latest bursts, ms | engine's own p99 ms | xruns JACK / device |",
               "|---|---|---|---|---|---|---|---|"]
        for i, r in enumerate(rep, 1):
            late = " ".join(f"{v:.1f}" for v in sorted(r["latencies_ms"])[-4:])
            md.append(f"| {i} | {r['budget_ms']:.1f} | {r['p50_ms']:.1f} | {r['p99_ms']:.1f} | {r['max_ms']:.1f} | {late} | {r['engine_p99_ms']:.1f} | "
                      f"{r['xruns_jack']} / {r['xruns_device']} |")
        md.append("")
    for svg, what in (("latency-48k-default.svg", "48 kHz, period 256, PortAudio, default"),
                      ("latency-48k-low-latency.svg", "48 kHz, period 64, PortAudio, --low-latency")):
        if os.path.exists(os.path.join(dest, svg)):
            md.append(f"![latency histogram, {what}]({svg})")
    md.append("")

# ---- accuracy vs latency
acc = [r for r in off if r.get("mode") == "accuracy"]
md += ["## 6. Accuracy against latency (per-speaker models, dev sets, mean of CXY, DPM, JJW)", "",
       "Added latency: the smoother's delay in a live stream (offline-only settings marked). The budget adds the device buffer,",
       "half the 30 ms analysis window (15 ms) and compute.", "",
       "| setting | smoother delay ms | lower lip r | upper lip r | aperture r |", "|---|---|---|---|---|"]
pts_ap, pts_ll = [], []
for r in acc:
    delay = "offline only" if r["live"] == "0" else r["smoother_delay_ms"]
    md.append(f"| {r['setting']} | {delay} | {r['lower']} | {r['upper']} | {r['aperture']} |")
    if r["live"] == "1" and "K256" not in r["setting"] and "whole" not in r["setting"]:
        pts_ap.append((float(r["smoother_delay_ms"]), float(r["aperture"])))
        pts_ll.append((float(r["smoother_delay_ms"]), float(r["lower"])))
svg_plot(os.path.join(dest, "accuracy-vs-latency.svg"), "Dev-set correlation against smoother delay (live settings)",
         "smoother delay (ms)", "correlation", [("aperture", pts_ap), ("lower lip", pts_ll)])
md += ["", "![accuracy vs latency](accuracy-vs-latency.svg)", ""]

# ---- memory and training
md += ["## 7. Memory", ""]
for r in live:
    if r.get("mode") == "rss":
        md.append(f"- {r['streams']} stream(s), model of {r['model_codewords']} codewords: process RSS {r['rss_streams_mb']} MB "
                  f"(model loaded: {r['rss_model_mb']} MB, before: {r['rss_base_mb']} MB), {r['per_stream_mb']} MB per stream")
model_file = "models/builtin/stem-pooled.sfm"
if os.path.exists(model_file):
    n = next((int(r["model_codewords"]) for r in live if r.get("mode") == "rss"), 0)
    if n:
        md.append(f"- model file: {os.path.getsize(model_file)} bytes for {n} codewords = {os.path.getsize(model_file)/n:.0f} bytes per codeword "
                  "(order 20 LSF + 14 PCs as fp32 = 136 B; segment index, energy and k-d search position 4 B each; in memory the blocked search copy of the LSFs adds 80 B and the bounded search's 8-bit cells 24 B)")
md += ["", "## 8. Training the 14-minute corpus (all.tsv, 3 speakers)", "",
       "| rep | utterances | audio min | codewords | load s (decode, resample, analyse, read trajectories) | train s (PCA, codebook) | total s |", "|---|---|---|---|---|---|---|"]
for r in off:
    if r.get("mode") == "train":
        md.append(f"| {r['rep']} | {r['utterances']} | {r['audio_min']} | {r['codewords']} | {r['load_wall_s']} | {r['train_wall_s']} | {r['total_wall_s']} |")
md.append("")
# ---- synth at process level and in batch
syn = [dict(re.findall(r"(\w+)=(\S+)", l)) for l in open(os.path.join(out, "synth.txt"))] if os.path.exists(os.path.join(out, "synth.txt")) else []
if syn:
    md += ["## 10. `speechface synth` as a user runs it: one 10-minute file, and a batch (`--manifest --jobs`)", "",
           "Process level: reading the WAV, analysis, synthesis, writing the CSV, with a speaker model (CXY, all texts);",
           "x real time = audio seconds / CPU seconds (user + system) of the process. Batch: `synth --manifest all.tsv",
           "--out-dir D --jobs N` over the corpus (every STEM-E2VA utterance), wall time on this machine's 2 cores.", "",
           "| mode | jobs | files | audio s | codewords | wall s | CPU s | files/s | x real time |", "|---|---|---|---|---|---|---|---|---|"]
    for r in syn:
        if r.get("mode") == "process":
            md.append(f"| process (rep {r['rep']}) | 1 | 1 | {r['audio_s']} | {r['codewords']} | {r['wall_s']} | {float(r['cpu_s']):.2f} | - | {r['x_realtime_cpu']} (CPU) |")
        elif r.get("mode") == "baseline":
            md.append(f"| process, baseline {r['rev']} (rep {r['rep']}) | 1 | 1 | {r['audio_s']} | {r['codewords']} | {r['wall_s']} | {float(r['cpu_s']):.2f} | - | {r['x_realtime_cpu']} (CPU) |")
        elif r.get("mode") == "compare":
            md.append(f"| the two CSVs byte-identical | | | | | | | | {r['same_csv']} |")
        else:
            md.append(f"| batch | {r['jobs']} | {r['files']} | {r['audio_s']} | - | {r['wall_s']} | {float(r['cpu_s']):.2f} | {r['files_per_s']} | {r['x_realtime_wall']} (wall) |")
    md.append("")

# ---- the head as a call camera (bench/call.py)
callmd = os.path.join(out, "call.md")
if os.path.exists(callmd):
    md += ["## 11. The viewer's head as a web-call camera, by the machine's speed (`bench/call.py`)", "",
           "Headless Chromium (SwiftShader WebGL) on this machine's 2 cores and pinned to one (a slower machine),",
           "with `speechface synth`'s real-time factor measured in the same run. Per call: the canvas's draw rate, the",
           "page's own lag (frame emission to draw, median), and at the far end of a call in one page the audio onset to",
           "mouth half open per burst (16 bursts), without the delay and with the page's (engine + page - one 20 ms packet).", ""]
    md += open(callmd).read().splitlines() + [""]

# ---- targets
def first(rows, **kw):
    return next((r for r in rows if all(r.get(k) == v for k, v in kw.items())), None)
tgt = ["## Targets: where we stand", "", "| target | measured | met |", "|---|---|---|"]
thr = [float(r["x_realtime"]) for r in off if r.get("mode") == "throughput" and r["candidates"] == "20"]
proc = [float(r["x_realtime_cpu"]) for r in syn if r.get("mode") == "process"]
if proc:
    tgt.append(f"| `speechface synth` >= 1000x real time, process level, one core, 10-minute file, speaker model | {min(proc):.0f}-{max(proc):.0f}x | {'yes' if min(proc) >= 1000 else 'no'} |")
if thr:
    tgt.append(f"| offline >= 1000x real time (speaker model, ~12k codewords here) | {min(thr):.0f}-{max(thr):.0f}x (K=20, the default); "
               f"{min(float(r['x_realtime']) for r in off if r.get('mode') == 'throughput' and r['candidates'] == '256'):.0f}x+ (K=256) | "
               f"{'yes (K=20)' if min(thr) >= 1000 else 'no'} |")
if 16384 in opt_pts and 16384 in floor_pts:
    r16 = opt_pts[16384] / floor_pts[16384]; r64 = opt_pts.get(65536, 0) / floor_pts.get(65536, 1)
    tgt.append(f"| weighter <= 1.5x the fp32 read floor | 16k: {r16:.2f}x, 64k: {r64:.2f}x (order 20) | {'yes' if r16 <= 1.5 else 'at 64k only' if r64 <= 1.5 else 'no'} |")
    if 16384 in default_floor_pts:
        d16 = opt_pts[16384] / default_floor_pts[16384]
        tgt.append(f"| weighter (K=256) <= 1.2x its floor (all LSFs + 256 PC rows) | 16k: {d16:.2f}x (order 20) | {'yes' if d16 <= 1.2 else 'no'} |")
    if 16384 in def_pts and 16384 in default_floor_pts:
        e16 = def_pts[16384] / default_floor_pts[16384]; e64 = def_pts.get(65536, 0) / default_floor_pts.get(65536, 1)
        tgt.append(f"| weighter at the default (K=20, bounded search) <= 1.2x the exhaustive read floor (all LSFs + 256 PC rows) | 16k: {e16:.2f}x, 64k: {e64:.2f}x (order 20) | {'yes' if e16 <= 1.2 else 'no'} |")
if sustained:
    best = max(sustained.values())
    tgt.append(f"| >= 800 real-time streams on 2 cores (zero drops, p99 service < 20 ms over all frames) at the default K=20; at K=256 | {sustained.get('20', 0)} (K=20); {sustained.get('256', 0)} (K=256); worst single stream's p99 < 20 ms: {sustained_worst.get('20', 0)} / {sustained_worst.get('256', 0)} | {'/'.join(k for k in ('K=20', 'K=256') if sustained.get(k[2:], 0) >= 800) or 'no'} |")
for l in jack:
    d = dict(re.findall(r"(\w+)=(\S+)", l))
    bud = re.search(r"latency budget ([\d.]+) ms", l); lat = re.search(r"p99 ([\d.]+) ms, max", l)
    if bud and lat:
        gap = float(lat.group(1)) - float(bud.group(1))
        tgt.append(f"| capture-to-emit p99 within 2 ms of the budget ({d['setting']}) | p99 {lat.group(1)} ms vs budget {bud.group(1)} ms ({gap:+.1f}) | {'yes' if abs(gap) <= 2 else 'no'} |")
        if d["setting"] == "default":
            tgt.append(f"| default budget <= 75 ms | {bud.group(1)} ms | {'yes' if float(bud.group(1)) <= 75 else 'no'} |")
        if d["setting"] == "low-latency":
            # the preset's smoother on per-speaker 30 ms models (its 20 ms twin for unseen speakers: docs/ACCURACY.md 6)
            a_def = first(acc, setting="causal-triangular-100ms"); a_low = first(acc, setting="held-triangular-100ms")
            if a_def and a_low:
                loss = float(a_def["aperture"]) - float(a_low["aperture"])
                ok = float(bud.group(1)) <= 40 and loss <= 0.015
                tgt.append(f"| low-latency setting <= 40 ms losing <= 0.015 aperture r | `--low-latency`: {bud.group(1)} ms, aperture {a_low['aperture']} vs {a_def['aperture']} (-{loss:.3f}, the held triangle on per-speaker models) | {'yes' if ok else 'no'} |")
for r in lat_rows:
    if "error" in r or r["rate_hz"] != 48000 or r["backend"] != "portaudio":
        continue
    if not r.get("low_latency") and r["period_frames"] == 256:
        tgt.append(f"| 48 kHz default: outside p99 <= 75 ms (PortAudio, period 256) | {r['p99_ms']:.1f} ms (budget {r['budget_ms']:.1f}) | {'yes' if r['p99_ms'] <= 75 else 'no'} |")
    if r.get("low_latency") and r["period_frames"] in (64, 128, 256):
        goal = 42 if r["period_frames"] == 256 else 40
        tgt.append(f"| 48 kHz `--low-latency`: outside p99 <= {goal} ms (PortAudio, period {r['period_frames']}) | {r['p99_ms']:.1f} ms (budget {r['budget_ms']:.1f}; xruns {r['xruns_jack']}) | {'yes' if r['p99_ms'] <= goal else 'no'} |")
tr = [float(r["total_wall_s"]) for r in off if r.get("mode") == "train"]
if tr:
    tgt.append(f"| training the 14-minute corpus <= 5 s | {min(tr):.2f}-{max(tr):.2f} s (load {min(float(r['load_wall_s']) for r in off if r.get('mode') == 'train'):.2f} s of it) | {'yes' if max(tr) <= 5 else 'no'} |")
def md_rows(path):
    """A markdown table's data rows (cells stripped), after its header and rule."""
    if not os.path.exists(path):
        return []
    lines = [l for l in open(path).read().splitlines() if l.startswith("|")]
    return [[c.strip() for c in l.strip().strip("|").split("|")] for l in lines[2:]]


serve_md = os.path.join(out, "serve.md")
if os.path.exists(serve_md):
    md += ["", "## 9. serve: N WebSocket clients streaming real speech in real time (48 kHz s16le, loopback)", "",
           "`bench_serve` (bench/run.sh): each client sends 20 ms messages of CXYFNE10 looped for 60 s, then "
           "`{\"end\": true}`, and asks for binary frames; the server is `speechface serve --threads 2` in its own "
           "process (two loops, each its connections' network and analysis). Server p50/p99: the frames' own emit - "
           "pose capture times; round trip: the client's send time of a pose's audio sample to the frame's arrival "
           "(includes the 20 ms message batching), over all frames and over the poses after each stream's first "
           "second; first frame: the hello's write to the first frame (every client connects at once). The client "
           "(one thread) shares the 2 cores. bench_live: the engine alone at the same load right after (`bench_live "
           "scale --rate 48000 --phases 16`, K = 256; its feeder thread included).", ""] + open(serve_md).read().strip().splitlines()
    rows = md_rows(serve_md)
    r400 = [r for r in rows if r[0] == "400"]
    if r400 and len(r400[0]) >= 13:
        r = r400[0]
        p99 = float(r[5].split("/")[1])
        ratio = float(r[12])
        tgt.append(f"| `bench_serve` 400 streams: zero drops, round trip p99 <= 100 ms (binary frames) | drops {r[2]} frames / {r[3]} blocks; p99 {p99:.1f} ms (after the first second {r[6]}) | {'yes' if r[2] == '0' and r[3] == '0' and p99 <= 100 else 'no'} |")
        tgt.append(f"| `serve` CPU per stream <= 1.5x `bench_live`'s at the same K (400 streams) | {r[8]} against {r[11]} cores: {ratio:.2f}x | {'yes' if ratio <= 1.5 else 'no'} |")
ab_md = os.path.join(out, "serve_ab.md")
if os.path.exists(ab_md):
    md += ["", "### 9b. What each lever bought: 400 calls, ABBA against the last main before them", "",
           "`bash bench/serve_ab.sh REV` (bench/run.sh, `SERVE_BASELINE_REV`, default 9dbfd46): runs in the order "
           "A B C D D C B A. A: that revision's server (one network thread, the analysis on a 2-worker pool, a "
           "JSON message a frame, streams built on the network thread). B: this tree's, JSON frames (two loops whose "
           "sessions drive their own streams where the audio arrives; streams built on a builder thread). C: binary "
           "frames. D: binary, `--threads 1`. Each row's bench_live (the engine alone at the same load) ran right "
           "after it. Server p99 counts from the audio's arrival in a read, so audio waiting in a socket for a "
           "busy loop (D: one loop on its one core) shows in the round trip only.", ""] + open(ab_md).read().strip().splitlines()
lb_md = os.path.join(out, "serve_lb.md")
if os.path.exists(lb_md):
    md += ["", "### 9c. Through HAProxy: 200 calls, and a replica killed mid-load", "",
           "`bash bench/serve_haproxy.sh` (bench/run.sh): deploy/run.sh's 3 replicas (`--threads 2` each) behind "
           "HAProxy 2.6 (deploy/haproxy.cfg) with Prometheus scraping, all on these 2 cores with the client; 200 "
           "calls (binary frames, 30 s) straight to the replicas (call i to replica i mod 3) and through HAProxy, "
           "interleaved; CPU of the 3 replicas together and of HAProxy from /proc. Last row: 60 calls through "
           "HAProxy, replica 1 killed -9 a third of the way in; its calls reconnect (100 ms backoff) to the others.",
           ""] + open(lb_md).read().strip().splitlines()
md[4:4] = tgt + [""]
open(os.path.join(dest, "RESULTS.md"), "w").write("\n".join(md) + "\n")
