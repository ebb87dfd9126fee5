#!/usr/bin/python3
"""The viewer's head as a web-call camera, measured (what tests/web/test_head.py asserts without
figures): how fast this machine draws the head (SwiftShader WebGL in headless Chromium), what the page
adds between a frame's emission and its draw, and at the far end of a call in one page the audio onset
to mouth half open per burst, without and with the camera's delay; beside them, in the same run, the
machine's speed: `speechface synth`'s real-time factor (CPU) on one minute of speech.
usage: python3 bench/call.py [--pin CPUS] [--label L] [--out bench/out/call.md]
  --pin 0: this process and so Chromium and chromedriver on CPU 0 only (a slower machine).
Appends one row per call to the markdown table in --out (bench/run.sh's "call" section; report.py
section 11) and prints key=value lines."""
import argparse, os, resource, subprocess, sys, tempfile, time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
DATA = os.environ.get("SPEECHFACE_DATA", os.path.join(ROOT, "..", "shared", "data"))

def synth_rtf(cli, tmp):
    """x real time (audio s / CPU s of the process, the best of 3) of `speechface synth` with the built-in
    model on a minute of speech."""
    import glob
    files = sorted(glob.glob(os.path.join(DATA, "stem-e2va", "audio", "CXY*.wav")))
    wav = os.path.join(tmp, "minute.wav")
    subprocess.run(["sox"] + files * 3 + [wav, "trim", "0", "60"], check=True, stderr=subprocess.DEVNULL)
    audio_s = float(subprocess.run(["soxi", "-D", wav], capture_output=True, text=True, check=True).stdout)
    best = None
    for _ in range(3):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([cli, "synth", "--model", os.path.join(ROOT, "models", "builtin", "stem-pooled.sfm"), "--audio", wav, "--out", os.path.join(tmp, "minute.csv")], check=True, stderr=subprocess.DEVNULL)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        best = max(best or 0, audio_s / cpu)
    return best

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pin"); ap.add_argument("--label", default="")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "out", "call.md"))
    args = ap.parse_args()
    if args.pin:
        os.environ["SPEECHFACE_PIN_CPUS"] = args.pin  # tests/chromium.py pins at import
    sys.path.insert(0, os.path.join(ROOT, "tests")); sys.path.insert(0, os.path.join(ROOT, "tests", "web"))
    import test_head  # the call and its offsets, as the test runs them
    from chromium import chromium, static_server
    test_head.REPO = ROOT
    label = args.label or ("CPU %s only" % args.pin if args.pin else "all %d CPUs" % os.cpu_count())
    tmp = tempfile.mkdtemp(prefix="sf-bench-call-")
    rtf = synth_rtf(os.path.join(ROOT, "build", "cli", "speechface"), tmp)
    utt = os.path.join(DATA, "stem-e2va", "audio", "CXYFNE11.wav")
    mic = os.path.join(tmp, "mic48k.wav")
    subprocess.run(["sox", utt, utt, utt, utt, "-r", "48000", "-b", "16", mic], check=True, stderr=subprocess.DEVNULL)
    with static_server(ROOT) as port:
        d = chromium(fake_wav=mic, window=(1400, 950))
        try:
            test_head.open_page(d, port, "", 20, 30)
            n0, t0 = d.execute_script("return window.sf.head.log.length"), time.time()
            time.sleep(5)
            draw_hz = (d.execute_script("return window.sf.head.log.length") - n0) / (time.time() - t0)
            st = d.execute_script("return window.sf.stats")
        finally:
            d.quit()
        lag = sorted(st["pageLagMs"])
        page_lag = lag[len(lag) // 2] if lag else float("nan")
        windows, period_s = test_head.call_windows(draw_hz)
        train = os.path.join(tmp, "bursts48k.wav")
        starts = test_head.burst_train(utt, train, tmp, period_s=period_s)
        rows = []
        for query, what in (("&av_delay_ms=0", "none"), ("", "the page's")):
            c = test_head.call(port, train, starts, query, " (%s delay)" % what, windows)
            rows.append((what, c))
    print("call_machine label=%s synth_x_realtime_cpu=%.0f head_draw_hz=%.1f page_lag_p50_ms=%.1f skipped_share=%.2f"
          % (label.replace(" ", "_"), rtf, draw_hz, page_lag, st["skipped"] / max(1, st["received"])))
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    new = not os.path.exists(args.out)
    with open(args.out, "a") as f:
        if new:
            f.write("| machine | synth x real time (CPU) | head drawn (Hz) | page lag p50 (ms, emission to draw) | delay | delay ms | far-end median (ms) | p90 of abs (ms) | received video fps |\n"
                    "|---|---|---|---|---|---|---|---|---|\n")
        for what, c in rows:
            print("call label=%s delay=%s delay_ms=%.1f median_ms=%+.1f p90_ms=%.1f fps=%.1f" % (label.replace(" ", "_"), what.replace(" ", "_").replace("'", ""),
                                                                                               c["delay"], c["median"], c["p90"], 1000 / c["interval_ms"]))
            f.write("| %s | %.0f | %.1f | %.1f | %s | %.1f | %+.1f | %.1f | %.1f |\n" % (label, rtf, draw_hz, page_lag, what, c["delay"], c["median"], c["p90"], 1000 / c["interval_ms"]))
    return 0

if __name__ == "__main__":
    sys.exit(main())
