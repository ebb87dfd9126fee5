#!/usr/bin/python3
"""speechface and its browser peers on the same audio, in one headless Chromium (Debian's chromium +
chromium-driver + python3-selenium). The peers come from the npm registry at the versions pinned in
bench/browser/peers.json, installed into bench/out/peers (never committed).
  - Two recordings, each back to back with 0.5 s of silence between, at 48 kHz (sox): Mandarin, the
    STEM-E2VA dev utterances (texts 10-12; --emotions NE by default, 'all' for all seven), each
    speaker's; English, the fixtures' EMA sets (hprc: 3 utterances, mocha, xrmb: 1 each), HeadAudio's
    own language.
  - Played once in the page (bench/browser/peers.html): speechface's in-page engine and HeadAudio on an
    AudioBufferSourceNode of it, wawa-lipsync on an <audio> element of the same file.
  - Mouth openness, one line each: speechface: aperture_mm (and jawOpen), with the default settings and
    with the lowLatency preset (a second node: the held triangle and the 20 ms twin); HeadAudio: the sum of its
    vowel visemes aa E I O U; wawa-lipsync: 1 when its one viseme is a vowel (aa E I O U), else 0,
    and its volume feature. NaN: a series that never moved within a speaker's speech frames.
    wlipsync is installed but not run: it needs a uLipSync profile, which its package does not ship.
  - Scored as the paper's Table 2: r against the true aperture (UL - LL on the vertical axis, z where
    the set has it, else y; the EMA at 60 Hz, missing samples left out) on the speech frames of each
    utterance (speechface's frame energy above the utterance's peak - 30 dB), the mean over a
    speaker's (a set's) utterances; each peer's one best lag within +-200 ms (12 frames).
usage: /usr/bin/python3 bench/peers.py [--emotions NE|all] [--cpu-runs N]   (after scripts/ci/setup.sh)
  - Latency: the burst train of `speechface latency` through the same page; per engine, onset -> the
    main thread holding its half-risen openness (one rule for all).
  - Compute: Chromium's CPU time (/proc: every process under this run's chromedriver) over the
    Mandarin playback with each peer listening alone, minus the same with none, per second of audio;
    --cpu-runs rounds (default 3) of all five in turn, each round's value shown and the median.
  - Goals, each against the peers of the same run: speechface's CPU at most HeadAudio's; lowLatency's
    p99 at most wawa-lipsync's; both presets' r above every peer's in both languages.
Prints Markdown tables; docs/BROWSER.md quotes them."""
import argparse, csv, os, shutil, subprocess, sys, time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "tests"))
from chromium import chromium, pearson, static_server  # tests/chromium.py
DATA = os.path.realpath(os.environ.get("SPEECHFACE_DATA", os.path.join(ROOT, "..", "shared", "data")))
OUT = os.path.join(ROOT, "bench", "out", "peers")
FPS = 60.0
GAP_S = 0.5
MAX_LAG = 12

def truth_aperture(csv_path, n_frames):
    """UL - LL on the vertical axis (z where the set has it, else y) at each 60 Hz frame, linearly
    between the sensor's samples; None where a sample beside it is missing (xrmb's empty cells)."""
    rows = list(csv.DictReader(open(csv_path)))
    ax = "z" if "UL_z" in rows[0] else "y"
    t, a = [], []
    for r in rows:
        if r["UL_" + ax] and r["LL_" + ax]:
            t.append(float(r["time_s"])); a.append(float(r["UL_" + ax]) - float(r["LL_" + ax]))
        else:
            t.append(float(r["time_s"])); a.append(None)
    out, j = [], 0
    for n in range(n_frames):
        x = n / FPS
        while j + 1 < len(t) and t[j + 1] < x: j += 1
        if j + 1 >= len(t) or a[j] is None or a[j + 1] is None: out.append(a[j] if j + 1 >= len(t) else None); continue
        w = (x - t[j]) / (t[j + 1] - t[j]) if t[j + 1] > t[j] else 0.0
        out.append(a[j] * (1 - w) + a[j + 1] * w)
    return out

def chromium_cpu_s(driver):
    """utime + stime of every live process under this driver's chromedriver (its Chromium and all of
    Chromium's children), seconds: another browser on the machine does not count."""
    tick = os.sysconf("SC_CLK_TCK")
    stats = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit(): continue
        try:
            f = open("/proc/%s/stat" % pid).read().rsplit(")", 1)[1].split()
            stats[int(pid)] = (int(f[1]), (int(f[11]) + int(f[12])) / tick)  # parent, CPU
        except OSError:
            continue
    root, total = driver.service.process.pid, 0.0
    for pid, (ppid, cpu) in stats.items():
        p = pid
        while p in stats and p != root and p > 1: p = stats[p][0]
        if p == root and pid != root: total += cpu
    return total

def run_page(offset, only, audio="audio.wav"):
    with static_server(ROOT) as port:
        driver = chromium()
        try:
            driver.get("http://127.0.0.1:%d/bench/browser/peers.html?audio=/bench/out/peers/%s%s" % (port, audio, "&only=" + only if only else ""))
            deadline = time.time() + offset + 30
            cpu0 = None
            while time.time() < deadline:
                if cpu0 is None and driver.execute_script("return !!(window.result && window.result.started)"): cpu0 = chromium_cpu_s(driver)
                r = driver.execute_script("return window.result && {d: window.result.done, e: window.result.errors}")
                if r and (r["d"] or r["e"]): break
                time.sleep(0.5)
            res = driver.execute_script("return window.result")
            cpu = chromium_cpu_s(driver) - (cpu0 if cpu0 is not None else 0.0)
        finally:
            driver.quit()
    return res, cpu

def half_rise_latency_ms(t_ms, v, onsets_ms):
    """Per burst: when the series, as the main thread has it, first reaches half-way from its level
    before the onset (median of the 200 ms before) to its peak in the 400 ms after; None if it never
    rises (peak - level below a tenth of the series' range)."""
    span = (max(v) - min(v)) or 1.0
    out = []
    for on in onsets_ms:
        before = sorted(x for t, x in zip(t_ms, v) if on - 200 <= t < on)
        after = [(t, x) for t, x in zip(t_ms, v) if on <= t < on + 400]
        if not before or not after: out.append(None); continue
        level = before[len(before) // 2]; peak = max(x for _, x in after)
        if peak - level < 0.1 * span: out.append(None); continue
        out.append(next(t for t, x in after if x >= level + 0.5 * (peak - level)) - on)
    return out

def sf_series(frames, when, n_grid):
    """A speechface node's frames on the recording's 60 Hz grid: aperture, jawOpen and energy (each
    frame carries its pose's AudioContext time; the buffer's sample 0 played at when)."""
    ap, jaw, energy = [None] * n_grid, [None] * n_grid, [None] * n_grid
    for t, a, j, e, *_ in frames:
        idx = int(round((t - when) * FPS))
        if 0 <= idx < n_grid: ap[idx], jaw[idx], energy[idx] = a, j, e
    return ap, jaw, energy

def latency_table():
    """The burst train of `speechface latency` (bench_browser train) through the same page: for each
    engine, onset -> the main thread holding the half-risen openness (every engine by this one rule;
    speechface's pose-centre figure is bench/browser.py's). Returns each engine's p99 (None: none seen)."""
    tool = os.path.join(ROOT, "build", "bench", "bench_browser")
    subprocess.run([tool, "train", "--rate", "48000", "--bursts", "30", "--seed", "1", "--out", OUT], check=True, capture_output=True)
    lines = open(os.path.join(OUT, "onsets.txt")).read().split()
    onsets = [1000 * int(x) / 48000.0 for x in lines[2:]]
    n = int(subprocess.run(["soxi", "-s", os.path.join(OUT, "bursts.wav")], capture_output=True, text=True, check=True).stdout)
    res, _ = run_page(n / 48000.0, None, "bursts.wav")
    # Times in the recording's own clock: the AudioContext's currentTime when the main thread held the
    # value, minus when its sample 0 played (speechface, HeadAudio); the <audio> element's own
    # currentTime (wawa-lipsync, in its own context).
    w = res["when"]
    series = {"speechface aperture_mm": ([1000 * (f[5] - w) for f in res["sf"]], [f[1] for f in res["sf"]]),
              "speechface lowLatency aperture_mm": ([1000 * (f[5] - w) for f in res["sfll"]], [f[1] for f in res["sfll"]]),
              "HeadAudio 0.1.0 (sum of aa E I O U)": ([1000 * (x[4] - w) for x in res["samples"]], [x[1] for x in res["samples"]]),
              "wawa-lipsync 0.0.2 (its volume feature)": ([1000 * x[5] for x in res["samples"]], [x[3] for x in res["samples"]])}
    print("\nLatency, %d bursts at 48 kHz: onset -> the main thread holds the half-risen openness\n" % len(onsets))
    print("| engine | detected | p50 ms | p99 ms |\n|---|---|---|---|")
    p99 = {}
    for name, (t, v) in series.items():
        lat = sorted(x for x in half_rise_latency_ms(t, v, onsets) if x is not None)
        if not lat: print("| %s | 0 / %d | - | - |" % (name, len(onsets))); p99[name] = None; continue
        p = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))]
        print("| %s | %d / %d | %.1f | %.1f |" % (name, len(lat), len(onsets), p(0.5), p(0.99)))
        p99[name] = p(0.99)
    return p99

def recording(name, utts):
    """utts (group, utt, wav, trajectory) back to back at 48 kHz, GAP_S apart, as OUT/name.wav:
    (its file name, its duration, each utterance's start, duration and true aperture)."""
    parts, offset, meta = [], 0.0, []
    for i, (grp, utt, wav, traj) in enumerate(utts):
        p = os.path.join(OUT, "%s%03d.wav" % (name, i))
        subprocess.run(["sox", "-V1", wav, "-r", "48000", "-c", "1", "-b", "16", p, "pad", "0", str(GAP_S)], check=True)
        n = int(subprocess.run(["soxi", "-s", p], capture_output=True, text=True, check=True).stdout)
        dur = n / 48000.0 - GAP_S
        meta.append({"grp": grp, "utt": utt, "start": offset, "dur": dur, "truth": truth_aperture(traj, int(dur * FPS))})
        parts.append(p); offset += n / 48000.0
    subprocess.run(["sox", "-V1"] + parts + [os.path.join(OUT, name + ".wav")], check=True)
    return name + ".wav", offset, meta

def accuracy_table(title, audio, offset, meta, groups):
    """One playback with every engine listening; each series' r per group at its best lag. Returns
    each series' mean."""
    res, _ = run_page(offset, None, audio)
    if res["errors"] or not res["done"]:
        raise SystemExit("peers: page errors %s" % res["errors"])
    n_grid = int(offset * FPS) + 1
    sf_ap, sf_jaw, energy = sf_series(res["sf"], res["when"], n_grid)
    ll_ap, _, _ = sf_series(res["sfll"], res["when"], n_grid)
    def grid_of(col, clock):  # the last sample at or before each grid instant of the recording's time
        stamp = (lambda x: x[4] - res["when"]) if clock == "context" else (lambda x: x[5])
        g, k, s = [None] * n_grid, 0, res["samples"]
        for n in range(n_grid):
            t = n / FPS
            while k + 1 < len(s) and stamp(s[k + 1]) <= t: k += 1
            if stamp(s[k]) <= t: g[n] = s[k][col]
        return g
    series = {"speechface aperture_mm": sf_ap, "speechface jawOpen": sf_jaw,
              "speechface lowLatency aperture_mm": ll_ap,
              "HeadAudio 0.1.0 (sum of aa E I O U)": grid_of(1, "context"),
              "wawa-lipsync 0.0.2 (vowel viseme: 1, else 0)": grid_of(2, "element"),
              "wawa-lipsync 0.0.2 (its volume feature)": grid_of(3, "element")}
    def score(s, lag):  # per group: mean per-utterance r on speech frames
        per = {}
        for m in meta:
            f0 = int(round(m["start"] * FPS)); n = len(m["truth"])
            es = [energy[f0 + i] for i in range(n) if f0 + i < n_grid and energy[f0 + i] is not None]
            if not es: continue
            gate = max(es) - 30.0
            xs, ys = [], []
            for i in range(n):
                g = f0 + i + lag
                if (0 <= g < n_grid and s[g] is not None and m["truth"][i] is not None and energy[f0 + i] is not None
                        and energy[f0 + i] > gate):
                    xs.append(s[g]); ys.append(m["truth"][i])
            r = pearson(xs, ys)
            if r == r: per.setdefault(m["grp"], []).append(r)
        return {k: sum(v) / len(v) for k, v in per.items()}
    print("\n%s\n" % title)
    print("| mouth openness | best lag ms | %s | mean |\n|%s" % (" | ".join(groups), "---|" * (len(groups) + 3)))
    means = {}
    for name, s in series.items():
        best = None
        for lag in range(-MAX_LAG, MAX_LAG + 1):
            sc = score(s, lag)
            mean = sum(sc.values()) / len(sc) if sc else float("nan")
            if best is None or mean > best[0] or (best[0] != best[0] and mean == mean): best = (mean, lag, sc)
        mean, lag, sc = best
        means[name] = mean
        print("| %s | %+.0f | %s | %.3f |" % (name, 1000 * lag / FPS, " | ".join("%.3f" % sc.get(k, float("nan")) for k in groups), mean))
    print("| wlipsync 1.3.1 | - | not run: needs a uLipSync profile (made in Unity), which its npm package does not ship |%s" % (" |" * len(groups)))
    return means

ENGINES = ["speechface", "speechface-ll", "headaudio", "wawa"]

def cpu_table(audio, offset, runs):
    """Rounds of a playback with none, then each engine alone, listening; Chromium's CPU over each,
    minus the round's none, per second of audio. Returns each engine's median."""
    per = {w: [] for w in ENGINES}
    nones = []
    for _ in range(runs):
        _, none = run_page(offset, "none", audio)
        nones.append(none)
        for who in ENGINES:
            _, cpu = run_page(offset, who, audio)
            per[who].append(1000 * (cpu - none) / offset)
    print("\nChromium's CPU over the Mandarin playback (%.1f s) with each one listening alone, minus none listening "
          "(%s s of CPU), per second of audio; %d rounds, all five in turn each round:\n" % (offset, ", ".join("%.2f" % x for x in nones), runs))
    print("| engine | CPU ms per s of audio, median | each round |\n|---|---|---|")
    med = {}
    for who in ENGINES:
        v = sorted(per[who]); med[who] = v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])
        label = {"speechface": "speechface", "speechface-ll": "speechface lowLatency", "headaudio": "HeadAudio",
                 "wawa": "wawa-lipsync (on the main thread)"}[who]
        print("| %s | %.1f | %s |" % (label, med[who], ", ".join("%.1f" % x for x in per[who])))
    return med

def main():
    ap = argparse.ArgumentParser(); ap.add_argument("--emotions", default="NE"); ap.add_argument("--cpu-runs", type=int, default=3)
    args = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    shutil.copy(os.path.join(ROOT, "bench", "browser", "peers.json"), os.path.join(OUT, "package.json"))
    subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--silent"], cwd=OUT, check=True)
    zh = []
    for spk in ["CXY", "DPM", "JJW"]:
        for r in csv.DictReader(open(os.path.join(DATA, "stem-e2va", spk + "-dev.tsv")), delimiter="\t"):
            if args.emotions == "all" or r["utt"][-4:-2] in args.emotions.split(","):  # speaker[gender]EMOTION+text
                zh.append((spk, r["utt"], os.path.join(DATA, "stem-e2va", r["audio"]), os.path.join(DATA, "stem-e2va", r["trajectory"])))
    en = []
    for corpus in ["hprc", "mocha", "xrmb"]:
        d = os.path.join(DATA, "fixtures", corpus)
        for r in csv.DictReader(open(os.path.join(d, "manifest.tsv")), delimiter="\t"):
            en.append((corpus, r["utt"], os.path.join(d, r["audio"]), os.path.join(d, r["trajectory"])))
    zh_audio, zh_s, zh_meta = recording("zh", zh)
    en_audio, en_s, en_meta = recording("en", en)
    print("peers: Mandarin %d utterances, %.1f s of audio; English %d utterances, %.1f s" % (len(zh), zh_s, len(en), en_s))
    r_zh = accuracy_table("Mandarin (STEM-E2VA dev, texts 10-12, seen speakers)", zh_audio, zh_s, zh_meta, ["CXY", "DPM", "JJW"])
    r_en = accuracy_table("English (fixtures: hprc, mocha, xrmb; unseen speakers and language)", en_audio, en_s, en_meta, ["hprc", "mocha", "xrmb"])
    p99 = latency_table()
    cpu = cpu_table(zh_audio, zh_s, args.cpu_runs)
    print("\nGoals, against the peers of this run:\n")
    print("| goal | speechface | the peer | met |\n|---|---|---|---|")
    for preset, who in [("speechface", "speechface"), ("speechface lowLatency", "speechface-ll")]:
        print("| %s CPU at most HeadAudio's (ms per s) | %.1f | %.1f | %s |" % (preset, cpu[who], cpu["headaudio"],
              "yes" if cpu[who] <= cpu["headaudio"] else "no, %.1f over" % (cpu[who] - cpu["headaudio"])))
    ll, wa = p99["speechface lowLatency aperture_mm"], p99["wawa-lipsync 0.0.2 (its volume feature)"]
    print("| lowLatency p99 at most wawa-lipsync's (ms) | %s | %s | %s |" % ("%.1f" % ll if ll is not None else "-", "%.1f" % wa if wa is not None else "-", "yes" if ll is not None and wa is not None and ll <= wa else
          ("no, %.1f over" % (ll - wa) if ll is not None and wa is not None else "-")))
    for lang, r in [("Mandarin", r_zh), ("English", r_en)]:
        peers = {k: v for k, v in r.items() if not k.startswith("speechface") and v == v}
        best_peer = max(peers.items(), key=lambda kv: kv[1])
        for name in ["speechface aperture_mm", "speechface lowLatency aperture_mm"]:
            print("| %s r above every peer's, %s | %.3f | %.3f (%s) | %s |" % (name, lang, r[name], best_peer[1], best_peer[0],
                  "yes" if r[name] > best_peer[1] else "no, %.3f under" % (best_peer[1] - r[name])))
    return 0

if __name__ == "__main__":
    sys.exit(main())
