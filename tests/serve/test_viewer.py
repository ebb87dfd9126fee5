#!/usr/bin/python3
"""The browser viewer in a real Chromium (headless, Debian's chromium + chromium-driver, driven by
python3-selenium). Chromium's fake microphone plays a real utterance; the page (?autostart=1) streams
it to `speechface serve` and draws the frames it gets back. Checks:
  - the aperture series the page received, aligned by frame index (best lag within +-0.5 s: the fake
    device starts before the page's stream does), correlates with offline
    `synth --smoother causal-triangular` of the same file: r >= 0.9;
  - every frame arrives, in order (indices 0..n-1), and the renderer draws or counts as skipped each one
    (sf.stats), whatever the page's draw rate;
  - the 3-D head (web/head.js) drew the frames: its jawOpen morph influence follows the received jawOpen
    (r >= 0.99 over at least 20 drawn frames spanning 0.2 of jawOpen), and its mouth box at the most open and most closed frames
    differs in more than 15 % of its pixels; the 2-D front diagram (second tab) differs too;
  - the page logged no console errors; round trips were measured;
  - a screenshot of the whole page is saved (docs/viewer.png with --screenshot);
  - a page served from another local port (a plain static server: another origin) that opens
    ws://127.0.0.1:PORT/stream and /frames?source=mic is refused: its onerror/onclose fire, no message
    arrives, and the server counts both in speechface_rejected_total{reason="origin"}.
usage: test_viewer.py SPEECHFACE_CLI WAV [--screenshot PNG]
Prints 'viewer: 1 passed, 0 failed' or fails with the reason; exit 77 (skip) only where Chromium
cannot start and CI is not set.
"""
import argparse, io, json, os, subprocess, sys, tempfile, time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from chromium import chromium, free_port, head_open_closed, pearson, pixel_share, rendered, save_page, static_server, wait_for_port  # tests/chromium.py

EVIL_PAGE = """<!doctype html><title>another site</title><script>
window.result = {};
for (const path of ["/stream", "/frames?source=mic"]) {
  const r = window.result[path] = {opened: false, error: false, closed: false, messages: 0};
  const ws = new WebSocket("ws://127.0.0.1:%d" + path);
  ws.onopen = () => { r.opened = true; ws.send(JSON.stringify({sample_rate: 16000})); };
  ws.onmessage = () => { r.messages++; };
  ws.onerror = () => { r.error = true; };
  ws.onclose = () => { r.closed = true; };
}
</script>"""


def cross_origin(driver, port, tmp):
    """A page of another origin (http://127.0.0.1:OTHER) must not get the server's WebSockets."""
    import urllib.request
    site = os.path.join(tmp, "site"); os.makedirs(site, exist_ok=True)
    open(os.path.join(site, "index.html"), "w").write(EVIL_PAGE % port)
    with static_server(site) as other:
        driver.get("http://127.0.0.1:%d/index.html" % other)
        deadline = time.time() + 10
        res = {}
        while time.time() < deadline:
            res = driver.execute_script("return window.result")
            if res and all(r["closed"] for r in res.values()): break
            time.sleep(0.1)
        for path, r in res.items():
            assert r["closed"] and r["error"] and not r["opened"] and r["messages"] == 0, "another origin's page on %s: %s" % (path, r)
        metrics = urllib.request.urlopen("http://127.0.0.1:%d/metrics" % port, timeout=5).read().decode()
        n = [float(l.split()[1]) for l in metrics.splitlines() if l.startswith('speechface_rejected_total{reason="origin"}')]
        assert n and n[0] >= 2, "origin refusals counted: %s" % n
        print("viewer: a page from http://127.0.0.1:%d: /stream and /frames refused (onerror + onclose, 0 messages; %d origin refusals counted)"
              % (other, n[0]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cli"); ap.add_argument("wav"); ap.add_argument("--screenshot")
    args = ap.parse_args()
    args.wav = os.path.abspath(args.wav)
    tmp = tempfile.mkdtemp(prefix="sf-viewer-")
    off = os.path.join(tmp, "off.csv")
    subprocess.run([args.cli, "synth", "--model", os.path.join(os.path.dirname(__file__), "../../models/builtin/stem-pooled.sfm"),
                    "--audio", args.wav, "--smoother", "causal-triangular", "--energy-ref", "live", "--out", off], check=True, stderr=subprocess.DEVNULL)
    lines = open(off).read().splitlines()
    head = lines[0].split(",")
    iu, il = head.index("UL_z"), head.index("LL_z")
    offline = [float(r.split(",")[iu]) - float(r.split(",")[il]) for r in lines[1:]]

    # The fake microphone plays the utterance at 48 kHz, the rate of real microphones (soxr via sox), and
    # the page's AudioContext runs at 48 kHz: the check then measures our path (AudioWorklet, WebSocket,
    # the server's resampler and analysis), not Chromium's file resampler (16 kHz files through it
    # measured r 0.79-0.88).
    mic = os.path.join(tmp, "mic48k.wav")
    subprocess.run(["sox", args.wav, "-r", "48000", "-b", "16", mic], check=True, stderr=subprocess.DEVNULL)
    port = free_port()
    server = subprocess.Popen([args.cli, "serve", "--listen", "127.0.0.1:%d" % port], stderr=open(os.path.join(tmp, "serve.log"), "w"))
    try:
        wait_for_port(port)
        try:
            driver = chromium(fake_wav=mic, window=(1400, 900), console=True)
        except Exception as e:
            msg = "viewer: Chromium could not start: %s" % str(e).splitlines()[0]
            if os.environ.get("CI"):
                print(msg + " (CI=true: required)"); return 1
            print(msg); return 77
        try:
            # The product page keeps its state to itself: window.sf only with ?test=1.
            driver.get("http://127.0.0.1:%d/" % port)
            exposed = driver.execute_script("return typeof window.sf")
            assert exposed == "undefined", "the viewer exposes window.sf without ?test=1: %s" % exposed
            driver.get("http://127.0.0.1:%d/?test=1&autostart=1&rate=48000" % port)
            duration = len(offline) / 60.0
            deadline = time.time() + duration + 15
            n = 0
            while time.time() < deadline:
                n = driver.execute_script("return window.sf.frames.length")
                if n >= len(offline) + 30: break
                time.sleep(0.25)
            frames, st = driver.execute_script("return [window.sf.frames.map(f => [f.frame, f.aperture_mm]), window.sf.stats]")
            if os.environ.get("SF_DEBUG"): print(driver.execute_script("return window.sf.frames.map(f => f.energy_db.toFixed(0)).join(\" \")"))
            rtts = driver.execute_script("return window.sf.rtts")
            errors = driver.execute_script("return window.sf.errors")
            frames_kind = driver.execute_script("return window.sf.hello && window.sf.hello.frames")
            assert frames_kind == "binary", "the viewer's hello asked for binary frames; the server's says %r" % frames_kind
            assert not errors, "page errors: %s" % errors
            assert len(frames) > len(offline) * 0.8, "page received %d frames for %d offline" % (len(frames), len(offline))
            # Every frame kept, in order, each drawn or counted as skipped by the renderer, whatever the
            # page's draw rate (a slow machine's software WebGL draws at 6-25 Hz).
            idx = [f for f, _ in frames]
            assert idx == list(range(len(idx))) and st["gaps"] == 0 and st["outOfOrder"] == 0 and st["received"] == len(idx) \
                and st["drawn"] > 0 and st["drawn"] + st["skipped"] == st["lastDrawn"] + 1 <= len(idx), "frames %d..%d, %d kept; stats %s" % (idx[0], idx[-1], len(idx), {k: v for k, v in st.items() if k != "pageLagMs"})
            print("viewer: frames 0..%d in order, none missing; the renderer drew %d and skipped %d" % (idx[-1], st["drawn"], st["skipped"]))
            got = {f: a for f, a in frames if a is not None}
            # The fake device starts before the page's stream does, by a fraction of a frame too: align at
            # 0.1-frame steps (linear interpolation of the page's series), within +-1 s.
            def at(x):
                i = int(x // 1); w = x - i
                if i in got and i + 1 in got: return got[i] * (1 - w) + got[i + 1] * w
                return None
            best = (-2.0, 0.0)
            for step in range(-600, 601):
                lag = step / 10.0
                xs, ys = [], []
                for t, a in enumerate(offline):
                    v = at(t + lag)
                    if v is not None: xs.append(v); ys.append(a)
                if len(xs) > 0.7 * len(offline): best = max(best, (pearson(xs, ys), lag))
            r, lag = best
            print("viewer: %d frames received, aperture r %.3f with offline synthesis at lag %.1f frames (%.0f ms)" % (len(frames), r, lag, lag * 1000 / 60))
            assert r >= 0.9, "aperture r %.3f < 0.9" % r
            rt = sorted(rtts)
            assert rt, "no round trip measured"
            print("viewer: round trip p50 %.1f ms, p99 %.1f ms (%d frames, binary frames)" % (rt[len(rt) // 2], rt[int(len(rt) * 0.99)], len(rt)))
            # the 3-D head: every frame it drew, its jawOpen influence against the jawOpen received
            log = driver.execute_script("return window.sf.head ? window.sf.head.log : null")
            assert log, "the 3-D head did not load: %s" % driver.find_element("id", "head-status").text
            drawn = [(j, v) for _, j, v in log if v is not None]
            r_head = pearson([j for j, _ in drawn], [v for _, v in drawn])
            print("viewer: 3-D head drew %d frames, its jawOpen influence vs received jawOpen r %.4f" % (len(drawn), r_head))
            spread = max(j for j, _ in drawn) - min(j for j, _ in drawn) if drawn else 0
            assert len(drawn) >= 20 and spread > 0.2 and r_head >= 0.99, "head: %d frames drawn (jawOpen range %.2f), r %.4f" % (len(drawn), spread, r_head)
            # open vs closed: render the most and least open received frame; compare the head's mouth box
            # and the 2-D front diagram
            k_open, k_closed, jaw, frac = head_open_closed(driver)
            print("viewer: 3-D head, jawOpen %.2f vs %.2f: %.1f %% of the mouth box's pixels differ" % (jaw[0], jaw[1], 100 * frac))
            assert frac > 0.15, "open and closed frames draw the same 3-D mouth (%.1f %%)" % (100 * frac)
            if args.screenshot:
                save_page(driver, k_open, args.screenshot)
                print("viewer: screenshot %s" % args.screenshot)
            driver.find_element("css selector", '.tab[data-tab="diagrams"]').click()
            frac = pixel_share(rendered(driver, "front", k_open), rendered(driver, "front", k_closed))
            print("viewer: 2-D front diagram: %.1f %% of its pixels differ" % (100 * frac))
            assert frac > 0.01, "open and closed frames draw the same mouth"
            logs = [l for l in driver.get_log("browser") if l["level"] == "SEVERE"]
            assert not logs, "console errors: %s" % logs
            cross_origin(driver, port, tmp)
        finally:
            driver.quit()
    finally:
        server.terminate()
        server.wait(timeout=10)
    print("viewer: 1 passed, 0 failed")
    return 0

if __name__ == "__main__":
    try:
        sys.exit(main())
    except AssertionError as e:
        print("viewer: FAIL: %s" % e); print("viewer: 0 passed, 1 failed"); sys.exit(1)
