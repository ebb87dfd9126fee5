#!/usr/bin/python3
"""The in-page engine for minutes in a real Chromium (headless): the fake microphone loops a STEM-E2VA
utterance at 48 kHz into the node (tests/wasm/soak.html) for SECONDS (or SPEECHFACE_BROWSER_SOAK_S;
default 180; bench/browser_soak.sh runs 1800). Checks:
  - every frame arrives: no index skipped, as many as the worklet made (its own count), and that
    count is the audio the node took (its quanta x 128 samples) x 60 Hz within the engine's look-ahead;
  - on the audio clock no gap between frames beyond one frame plus a render quantum (and a sample);
  - the worklet allocates nothing once running: its JS heap (the DevTools protocol's own target for
    the AudioWorklet, Runtime.getHeapUsage every 2 s, never collected by us) is the same byte for byte
    between at least 3 in 4 readings (a steady allocation, even one 12-byte heap number a quantum,
    4.5 KB/s, changes every one: the old worklet's frame objects and Date.now calls did; what moves it
    otherwise is the engine's code being compiled and the start-up's garbage collected) and ends less
    than 1 MB above its lowest;
  - the page's JS heap after a forced collection (HeapProfiler.collectGarbage) grows by under 1 MB from
    the warm-up to the end;
  - no page error and no console error.
Prints the figures (frame counts, the largest arrival gap on the page's clock, the heaps over time).
usage: test_soak.py REPO [SECONDS]
Exit 77 (skip) where Chromium, the wasm build or the data is missing and CI is not set."""
import os, subprocess, sys, tempfile, time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from chromium import Cdp, chromium, open_and_wait, static_server  # tests/chromium.py

WARMUP_S = 20

def skip_or_fail(msg):
    print(msg, file=sys.stderr)
    sys.exit(1 if os.environ.get("CI") else 77)

def main():
    repo = os.path.abspath(sys.argv[1])
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else float(os.environ.get("SPEECHFACE_BROWSER_SOAK_S", "180"))
    data = os.path.realpath(os.environ.get("SPEECHFACE_DATA", os.path.join(repo, "..", "shared", "data")))
    src = os.path.join(data, "stem-e2va", "audio", "CXYFNE11.wav")
    if not os.path.exists(src): skip_or_fail("test_soak: %s missing" % src)
    if not os.path.exists(os.path.join(repo, "js", "dist", "speechface.wasm")): skip_or_fail("test_soak: js/dist/speechface.wasm missing")
    tmp = tempfile.mkdtemp()
    wav = os.path.join(tmp, "loop48.wav")
    subprocess.run(["sox", "-V1", src, "-r", "48000", "-b", "16", wav], check=True)
    failures = []
    with static_server(repo) as port:
        try:
            d = chromium(fake_wav=wav, loop=True, console=True)
        except Exception as e:
            skip_or_fail("test_soak: no Chromium: %s" % e)
        try:
            errs = open_and_wait(d, "http://127.0.0.1:%d/tests/wasm/soak.html" % port,
                                 "window.sf && (window.sf.ready || window.sf.errors.length > 0)", "window.sf.errors")
            if errs: raise SystemExit("test_soak: the page failed: %s" % errs)
            cdp = Cdp(d)
            if "worklet" not in cdp.sessions: raise SystemExit("test_soak: DevTools shows no AudioWorklet target")
            time.sleep(WARMUP_S)
            cdp.call("HeapProfiler.collectGarbage", None, "page")
            page0 = cdp.call("Runtime.getHeapUsage", None, "page")["usedSize"]
            worklet = []
            t0 = time.time()
            while time.time() - t0 < seconds - WARMUP_S:
                worklet.append(cdp.call("Runtime.getHeapUsage", None, "worklet")["usedSize"])
                time.sleep(min(2, max(0.5, seconds - WARMUP_S - (time.time() - t0))))
            worklet.append(cdp.call("Runtime.getHeapUsage", None, "worklet")["usedSize"])
            cdp.call("HeapProfiler.collectGarbage", None, "page")
            page1 = cdp.call("Runtime.getHeapUsage", None, "page")["usedSize"]
            d.execute_script("window.sf.ctx.suspend()")
            time.sleep(0.5)
            sf = d.execute_script("const s = window.sf; return {frames: s.frames, missing: s.missing, last: s.last, "
                                  "maxEmitGapS: s.maxEmitGapS, maxArrivalGapMs: s.maxArrivalGapMs, gapsOver50Ms: s.gapsOver50Ms, "
                                  "errors: s.errors}")
            d.set_script_timeout(10)
            st = d.execute_async_script("window.sf.freshStats(arguments[arguments.length - 1])")
            console = [l for l in d.get_log("browser") if l.get("level") == "SEVERE"]
            cdp.close()
        finally:
            d.quit()
    audio_s = st["quanta"] * 128 / 48000.0
    quantum_s = 128 / 48000.0
    print("soak: %.0f s of audio into the node, %d frames (the worklet counted %d, %.1f expected at 60 Hz), "
          "%d skipped; largest gap between frames on the audio clock %.2f ms, on arrival in the page %.1f ms "
          "(%d over 50 ms); worklet heap %d .. %d bytes over %d readings; page heap after collection %d -> %d bytes"
          % (audio_s, sf["frames"], st["frames"], audio_s * 60, sf["missing"], 1000 * sf["maxEmitGapS"],
             sf["maxArrivalGapMs"], sf["gapsOver50Ms"], min(worklet), max(worklet), len(worklet), page0, page1))
    if sf["missing"] != 0: failures.append("%d frame indices skipped" % sf["missing"])
    if sf["frames"] != st["frames"]: failures.append("the page has %d frames, the worklet made %d" % (sf["frames"], st["frames"]))
    # The last frame trails the newest audio by the look-ahead (half a window) and the smoother's delay.
    if not (audio_s * 60 - 5 <= st["frames"] <= audio_s * 60 + 1):
        failures.append("%d frames for %.2f s of audio (%.1f at 60 Hz)" % (st["frames"], audio_s, audio_s * 60))
    if sf["maxEmitGapS"] > 1 / 60.0 + quantum_s + 1 / 48000.0:
        failures.append("a gap of %.2f ms between frames on the audio clock" % (1000 * sf["maxEmitGapS"]))
    changed = sum(1 for a, b in zip(worklet, worklet[1:]) if a != b)
    print("soak: the worklet's heap changed between %d of %d readings 2 s apart" % (changed, len(worklet) - 1))
    if changed > (len(worklet) - 1) / 4.0:
        failures.append("the worklet's heap changed between %d of %d readings: it allocates as it runs (%s)" % (changed, len(worklet) - 1, worklet))
    if worklet[-1] - min(worklet) >= 1 << 20:
        failures.append("the worklet's heap grew by %d bytes" % (worklet[-1] - min(worklet)))
    if page1 - page0 >= 1 << 20: failures.append("the page's heap grew by %d bytes after collection" % (page1 - page0))
    if sf["errors"]: failures.append("page errors: %s" % sf["errors"])
    if console: failures.append("console errors: %s" % console)
    for f in failures: print("FAIL: " + f, file=sys.stderr)
    sys.exit(1 if failures else 0)

if __name__ == "__main__":
    main()
