#!/usr/bin/python3
"""The JS package's in-page engine in a real Chromium (headless; Debian's chromium, chromium-driver,
python3-selenium). A plain static server (python3 -m http.server) hands out the repository; the page
(tests/wasm/page.html) runs speechface.wasm in an AudioWorklet on Chromium's fake microphone, which
plays a STEM-E2VA utterance at 48 kHz. Checks:
  - the page's frames equal the native C API's (capi_frames) for the very samples the node received
    (it keeps them: recordSeconds): same indices, points within 1e-3 mm but for at most one run a 100
    frames no longer than the smoother's triangle, all within 0.2 mm (a rare swap at the edge of the K
    nearest, from float rounding between builds);
  - the page's aperture series correlates with native `speechface live --input` of the same 48 kHz
    file at r >= 0.9 (best lag within +-1 s: the fake device starts before the node does);
  - no page errors; a missing model URL and bad model bytes reject with SpeechfaceError naming them;
  - the viewer (web/index.html) from the same static server runs the engine in the page (no serve):
    it keeps every frame in order (indices 0..n-1, each drawn or counted as skipped by its renderer),
    they equal the native C API's on what its node received (?record_s=8), and follow native `live
    --input` at r >= 0.9; --screenshot saves it mid-utterance (docs/viewer-wasm.png);
  - prints the worklet's compute per frame (its own clock) and the in-page budget.
usage: test_browser.py SPEECHFACE_CLI CAPI_FRAMES WAV REPO [--screenshot PNG]
Exit 77 (skip) where Chromium or the wasm build is missing and CI is not set; under CI=true, a failure.
"""
import json, os, subprocess, sys, tempfile, time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from chromium import chromium, pearson, static_server  # tests/chromium.py

def align(page, native):
    """r of the page's aperture series against native's: one lag at 0.1-frame steps within +-1 s, then
    each second of the file its own lag within +-1 frame of it (the fake device's clock slips)."""
    # The fake device starts before the node does, by a fraction of a frame too: align at 0.1-frame
    # steps (the page's series linearly interpolated), within +-1 s.
    def at(x):
        i = int(x // 1); w = x - i
        return page[i] * (1 - w) + page[i + 1] * w if 0 <= i and i + 1 < len(page) else None
    best = (-2.0, 0.0)
    for step in range(-600, 601):
        xs, ys = [], []
        for t, a in enumerate(native):
            v = at(t + step / 10.0)
            if v is not None: xs.append(v); ys.append(a)
        if len(xs) > 0.8 * len(native): best = max(best, (pearson(xs, ys), step / 10.0))
    r_global, lag = best
    # Chromium's fake device runs on its own clock and slips by parts of a 10 ms buffer now and then
    # (the frames above equal the native engine's on what arrived, so the slips are the device's):
    # each second of the file takes its own lag within +-1 frame of the global one, then r over all.
    xs, ys = [], []
    for w0 in range(0, len(native), 60):
        seg = list(range(w0, min(w0 + 60, len(native))))
        cands = []
        for k in range(-10, 11):
            l = lag + k / 10.0
            pairs = [(at(t + l), native[t]) for t in seg if at(t + l) is not None]
            if len(pairs) == len(seg) and len(seg) > 2:
                cands.append((pearson([p for p, _ in pairs], [q for _, q in pairs]), pairs))
        if cands:
            pairs = max(cands, key=lambda c: c[0])[1]
            xs += [p for p, _ in pairs]; ys += [q for _, q in pairs]
    r = pearson(xs, ys)
    return r, r_global, lag

def against_native(capi_frames, received, frames, who):
    """frames: [index, points] the page made; received: base64 float32 of what its node received. Runs
    the native C API on exactly that audio; every frame must match it (see the comment below)."""
    import base64
    raw = base64.b64decode(received)
    out = subprocess.run([capi_frames, "48000"], input=raw, capture_output=True, check=True).stdout.decode().split("\n")
    nat = [list(map(float, l.split())) for l in out if l.strip()]
    n_rx = len(raw) // 4
    usable = [f for f in frames if f[0] < len(nat) and (f[0] + 6) * 800 < n_rx]  # clear of the recording's end
    d = [max(abs(a - b) for a, b in zip(f[1], nat[f[0]][2:2 + len(f[1])])) for f in usable]
    assert len(usable) > 100 and all(nat[f[0]][0] == f[0] for f in usable), "%s: frame indices (%d usable)" % (who, len(usable))
    # Float rounding differs between builds (wasm SIMD128 without FMA; native AVX-512 clones, and -O2 for
    # the sanitizer builds): a codeword at the edge of the K nearest can swap on a rare analysis frame, a
    # step of hundredths of a mm there, which the 100 ms triangle spreads over up to 7 output frames (a
    # fresh-clone CI's ASan stage saw one: 5 frames, max 0.075 mm). So: every frame within 0.2 mm, and the
    # frames off by more than 1e-3 mm form at most one run a 100 frames (at least one allowed), none
    # longer than the triangle. A wrong engine differs on long stretches and fails both.
    exact = sum(x <= 1e-3 for x in d)
    runs, k = [], 0
    while k < len(d):
        if d[k] > 1e-3:
            j = k
            while j < len(d) and d[j] > 1e-3 and usable[j][0] == usable[k][0] + (j - k): j += 1
            runs.append(j - k); k = j
        else:
            k += 1
    print("%s: %d frames on the %.2f s the node received: %d within 1e-3 mm of the native C API's (%d runs off: %s), the largest difference %.1e mm"
          % (who, len(usable), n_rx / 48000, exact, len(runs), runs, max(d)))
    assert max(d) <= 0.2 and len(runs) <= max(1, len(d) // 100) and all(n <= 7 for n in runs), \
        "%s: points differ from the native C API: %d of %d within 1e-3 mm in %d runs %s, max %g mm" % (who, exact, len(d), len(runs), runs, max(d))

RECORDED = "const done = arguments[arguments.length - 1]; window.sf.recorded().then(done, (e) => done(String(e)))"

def skip(msg):
    if os.environ.get("CI") == "true":
        print(msg + " (CI=true: required)"); sys.exit(1)
    print(msg); sys.exit(77)

def main():
    cli, capi_frames, wav, repo = sys.argv[1], sys.argv[2], os.path.abspath(sys.argv[3]), os.path.abspath(sys.argv[4])
    shot = sys.argv[sys.argv.index("--screenshot") + 1] if "--screenshot" in sys.argv else None
    if not os.path.exists(os.path.join(repo, "js/dist/speechface.wasm")):
        skip("browser: js/dist/speechface.wasm is missing (bash scripts/build-wasm.sh)")
    if not os.path.exists(wav):
        skip("browser: %s is missing" % wav)
    tmp = tempfile.mkdtemp(prefix="sf-wasm-browser-")
    mic = os.path.join(tmp, "mic48k.wav")
    subprocess.run(["sox", wav, "-r", "48000", "-b", "16", mic], check=True, stderr=subprocess.DEVNULL)
    native_out = os.path.join(tmp, "native.jsonl")
    subprocess.run([cli, "live", "--input", mic, "--sink", "jsonl", "--out", native_out, "--quiet"], check=True)
    native = [json.loads(l)["aperture_mm"] for l in open(native_out)]
    def wait_frames(driver, want):  # until the page has want frames, an error, or the file's time + 20 s
        deadline = time.time() + len(native) / 60.0 + 20
        while time.time() < deadline:
            st = driver.execute_script("return {n: window.sf ? window.sf.frames.length : 0, e: window.sf ? window.sf.errors : []}")
            if st["e"] or st["n"] >= want: break
            time.sleep(0.25)
    with static_server(repo) as port:
        try:
            viewer = chromium(fake_wav=mic, window=(1400, 900))  # each session its own fake device
        except Exception as e:
            skip("browser: Chromium could not start: %s" % str(e).splitlines()[0])
        try:
            viewer.get("http://127.0.0.1:%d/web/index.html?test=1&autostart=1&rate=48000&record_s=8" % port)
            wait_frames(viewer, len(native) + 60)
            vsf = viewer.execute_script("return {engine: window.sf.engine, errors: window.sf.errors, status: document.getElementById('status').textContent, "
                                        "budget: document.getElementById('budget').textContent, frames: window.sf.frames.map(f => f.aperture_mm), "
                                        "points: window.sf.frames.map(f => [f.frame, window.sf.hello.points.map(n => f.points[n])]), stats: window.sf.stats}")
            vreceived = viewer.execute_async_script(RECORDED)
            if shot:
                ap = vsf["frames"]; i = max(range(len(ap)), key=lambda k: ap[k])  # the widest-open mouth
                viewer.execute_script("window.sf.render(%d)" % i)
                viewer.save_screenshot(shot)
        finally:
            viewer.quit()
        driver = chromium(fake_wav=mic, console=True)
        try:
            driver.get("http://127.0.0.1:%d/tests/wasm/page.html" % port)
            wait_frames(driver, len(native) + 60)
            sf = driver.execute_script("return window.sf")
            received = driver.execute_async_script(RECORDED)
            console = [l for l in driver.get_log("browser") if l.get("level") == "SEVERE"]
        finally:
            driver.quit()
    assert not sf["errors"], "page errors: %s" % sf["errors"]
    assert not sf["badInputs"], "bad inputs: %s" % sf["badInputs"]
    expected = ("favicon", "/no/such/model.sfm")  # the page asks for the missing model on purpose
    assert not [l for l in console if not any(x in l["message"] for x in expected)], "console errors: %s" % console
    frames = sf["frames"]
    # The engine against the native C API on exactly what the node received.
    against_native(capi_frames, received, [[f[0], f[4]] for f in frames], "browser")
    assert len(frames) >= len(native), "page made %d frames for the file's %d" % (len(frames), len(native))
    page = [f[1] for f in frames]
    r, r_global, lag = align(page, native)
    if os.environ.get("SF_DEBUG"):
        json.dump({"page": page, "native": native, "lag": lag}, open("/tmp/sf-browser-debug.json", "w"))
    st = sf["stats"] or {}
    lat = sorted(f[3] for f in frames)
    print("browser: %d frames, aperture r %.4f with native live --input (one lag: %.4f at %.1f frames); worklet compute %.3f ms/frame "
          "(clock %s; engine's own mean %.3f ms); budget engine %.1f ms + quantum %.2f ms + baseLatency %.1f ms; "
          "pose -> emit in AudioContext time p50 %.1f ms" %
          (len(frames), r, r_global, lag, st.get("computeMsPerFrame", float("nan")), sf["clock"],
           st.get("engine", {}).get("computeMeanMs", float("nan")), sf["budget"]["engine"], sf["budget"]["quantum"],
           sf["budget"]["baseLatency"], 1000 * lat[len(lat) // 2]))
    # 0.9, as the serve viewer's test through the same fake device: runs here measured 0.943-0.994 (the
    # device's delivery varies run to run; the exact check above is the engine's).
    assert r >= 0.9, "aperture r %.4f < 0.9" % r
    # The viewer (web/) from the same static server: it runs the engine itself.
    assert vsf["engine"] == "wasm" and not vsf["errors"], "viewer: engine %s, errors %s" % (vsf["engine"], vsf["errors"])
    assert len(vsf["frames"]) >= len(native), "viewer made %d frames" % len(vsf["frames"])
    # The viewer keeps every frame the engine made, in order, whatever its draw rate (a slow page skips
    # drawing some, and counts them), and they are the engine's on what its node received.
    vst, idx = vsf["stats"], [f[0] for f in vsf["points"]]
    assert idx == list(range(len(idx))) and vst["gaps"] == 0 and vst["outOfOrder"] == 0, \
        "viewer: frames %d..%d, %d kept, %d gaps, %d out of order" % (idx[0], idx[-1], len(idx), vst["gaps"], vst["outOfOrder"])
    assert vst["received"] == len(idx) and vst["drawn"] > 0 and vst["drawn"] + vst["skipped"] == vst["lastDrawn"] + 1 <= len(idx), \
        "viewer: stats %s for %d frames kept" % (
        {k: v for k, v in vst.items() if k != "pageLagMs"}, len(idx))
    against_native(capi_frames, vreceived, vsf["points"], "viewer")
    vr, _, vlag = align(vsf["frames"], native)
    lag = sorted(vst["pageLagMs"])
    print("viewer from a static server: engine %s (%s), budget %s; %d frames, %d drawn and %d skipped by the renderer (page lag, emission to draw, p50 %.1f ms); "
          "aperture r %.4f with native at lag %.1f frames%s"
          % (vsf["engine"], vsf["status"], vsf["budget"], len(idx), vst["drawn"], vst["skipped"], lag[len(lag) // 2] if lag else float("nan"),
             vr, vlag, "; screenshot " + shot if shot else ""))
    # The engine is ready before the microphone opens (capture.js startMic), so the node hears the file from
    # its start on a slow machine too (a later start left < 80 % of the file to align, and a wrong lag).
    assert vr >= 0.9, "viewer aperture r %.4f < 0.9" % vr
    print("browser: 2 passed, 0 failed")

if __name__ == "__main__":
    main()
