#!/usr/bin/python3
"""The viewer's 3-D head, a dropped avatar and the head as a web-call camera, in a real Chromium
(headless, Debian's chromium + chromium-driver under python3-selenium, WebGL on SwiftShader). A plain
static server hands out the repository; the viewer (web/index.html?engine=wasm) runs the engine in the
page on Chromium's fake microphone. Checks:
  1. avatars: a .glb with the 12 ARKit mouth morph targets, written here by three.js' own GLTFExporter
     under Node (tests/web/make_glb.mjs), loads through the file picker and reports "12 of 12 names";
     its jawOpen influence follows the received jawOpen (r >= 0.99 over what was drawn); a VRM 1.0 made
     the same way loads through three-vrm, reports its 5 viseme expressions and its "aa" follows the
     received aa (r >= 0.99); a .glb with
     other names, dropped on the head (a drop event carrying the file), reports "0 of 12 names" and
     lists the 12 as missing; the own head then comes back;
  2. a call in one page: the microphone plays a train of real speech bursts (a STEM-E2VA utterance's
     loudest 300 ms, every 1.2 s or longer where the page draws slowly); the viewer's camera (the head's
     canvas.captureStream(0), a frame requested at each drawn pose, and the microphone delayed by the
     page's measured lag: the in-page budget plus emission-to-draw, less one 20 ms packet) goes through two
     RTCPeerConnections joined in the page. On the receiving side the decoded video is drawn to a canvas
     at each frame (requestVideoFrameCallback) and the received audio's level is read in an AudioWorklet.
     Per burst, the offset from the audio's onset to the mouth half open (half-way from its rest to its
     peak dark share in the mouth box), once with no delay (?av_delay_ms=0) and once with the page's:
     the mouth opens on 3 of 4 bursts or more; the delay is the engine's lag plus the page's measured
     one less a packet, and moves the median offset by itself (give or take a received frame interval
     and the change in the far end's jitter buffers). The windows around each onset widen to hold 3 frames before and
     6 after at the draw rate measured first; below 4 Hz the test fails saying the machine cannot run
     it. The p90 and draw rates are printed; bench/call.py measures them with the machine's speed;
  3. no console errors and no request left the static server's origin.
usage: test_head.py REPO WAV [--screenshot PNG]
Prints 'head: N passed, 0 failed'. Exit 77 (skip) where Chromium cannot start and CI is not set.
"""
import argparse, json, os, statistics, subprocess, sys, tempfile, time, wave

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from chromium import chromium, head_open_closed, pearson, save_page, static_server  # tests/chromium.py

HERE = os.path.dirname(os.path.abspath(__file__))

def skip(msg):
    if os.environ.get("CI") == "true":
        print(msg + " (CI=true: required)"); sys.exit(1)
    print(msg); sys.exit(77)

def burst_train(src, out, tmp, burst_s=0.3, period_s=1.2, count=16):
    """A train of the utterance's loudest 300 ms (5 ms fades), every 1.2 s, at 48 kHz."""
    w = wave.open(src)
    rate, n = w.getframerate(), w.getnframes()
    assert w.getsampwidth() == 2 and w.getnchannels() == 1, "expected 16-bit mono: " + src
    import array
    x = array.array("h", w.readframes(n))
    L = int(burst_s * rate)
    step = rate // 100
    energy = lambda a: sum(v * v for v in x[a:a + L:4])
    start = max(range(0, n - L, step), key=energy)
    fade = int(0.005 * rate)
    burst = [x[start + i] * min(1.0, i / fade, (L - 1 - i) / fade) for i in range(L)]
    lead = int(1.0 * rate)
    y = [0.0] * (lead + count * int(period_s * rate) + rate)
    onsets = []
    for k in range(count):
        o = lead + k * int(period_s * rate)
        onsets.append(o / rate)
        for i, v in enumerate(burst): y[o + i] = v
    raw = os.path.join(tmp, "bursts16k.wav")
    wo = wave.open(raw, "wb"); wo.setnchannels(1); wo.setsampwidth(2); wo.setframerate(rate)
    wo.writeframes(array.array("h", (int(max(-32768, min(32767, v))) for v in y)).tobytes()); wo.close()
    subprocess.run(["sox", raw, "-r", "48000", "-b", "16", out], check=True, stderr=subprocess.DEVNULL)
    return onsets

def open_page(driver, port, query, frames_wanted, timeout_s):
    driver.get("http://127.0.0.1:%d/web/index.html?test=1&engine=wasm&autostart=1&rate=48000%s" % (port, query))
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        st = driver.execute_script("return [window.sf.frames.length, window.sf.errors, !!window.sf.head]")
        if st[1]: raise AssertionError("page errors: %s" % st[1])
        if st[0] >= frames_wanted and st[2]: return
        time.sleep(0.1)
    raise AssertionError("the page drew %d frames in %d s (wanted %d; head loaded: %s)" % (st[0], timeout_s, frames_wanted, st[2]))

def check_console(driver, port):
    logs = driver.get_log("browser")
    severe = [l for l in logs if l["level"] == "SEVERE"]
    assert not severe, "console errors: %s" % severe
    urls = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    foreign = [u for u in urls if not u.startswith("http://127.0.0.1:%d/" % port) and not u.startswith(("blob:", "data:"))]
    assert not foreign, "requests beyond the page's own server: %s" % foreign
    return len(urls)

def load_avatar(driver, path, drop=False):
    """Picks (or drops on the head) the file at path; the page's report once it has one."""
    driver.execute_script("window.sf.avatar = null")
    if drop:
        b64 = __import__("base64").b64encode(open(path, "rb").read()).decode()
        driver.execute_script("""
          const bytes = Uint8Array.from(atob(arguments[0]), (c) => c.charCodeAt(0));
          const dt = new DataTransfer(); dt.items.add(new File([bytes], arguments[1]));
          document.getElementById("head").dispatchEvent(new DragEvent("drop", { dataTransfer: dt, bubbles: true, cancelable: true }));""",
                              b64, os.path.basename(path))
    else:
        driver.find_element("id", "avatar").send_keys(path)
    deadline = time.time() + 10
    while time.time() < deadline:
        rep = driver.execute_script("return window.sf.avatar")
        if rep: return rep
        time.sleep(0.1)
    raise AssertionError("%s: no report in 10 s" % os.path.basename(path))

def drives(driver, seconds):
    """[received value, driven value] of each frame the head drew over the next seconds."""
    n0 = driver.execute_script("return window.sf.head.log.length")
    time.sleep(seconds)
    log = driver.execute_script("return window.sf.head.log.slice(arguments[0])", n0)
    return [(j, v) for _, j, v in log if v is not None]

def avatars(driver, port, tmp):
    subprocess.run(["node", os.path.join(HERE, "make_glb.mjs"), os.path.join(REPO, "web"), tmp], check=True, stdout=subprocess.DEVNULL)
    rep = load_avatar(driver, os.path.join(tmp, "arkit.glb"))
    assert not rep.get("error"), "arkit.glb: %s" % rep
    assert rep["kind"] == "glb" and rep["summary"] == "12 of 12 names" and not rep["missing"], "arkit.glb report: %s" % rep
    drawn = drives(driver, 2.5)
    assert len(drawn) >= 30, "arkit.glb drove %d frames" % len(drawn)
    r = pearson([j for j, _ in drawn], [v for _, v in drawn])
    spread = max(j for j, _ in drawn) - min(j for j, _ in drawn)
    print("head: arkit.glb: %s, its jawOpen influence vs received jawOpen r %.4f over %d drawn frames (jawOpen range %.2f)"
          % (rep["summary"], r, len(drawn), spread))
    assert spread > 0.2 and r >= 0.99, "arkit.glb jawOpen influence r %.4f, range %.2f" % (r, spread)
    # a VRM 1.0: its viseme expressions, set by three-vrm from the frames' visemes
    rep = load_avatar(driver, os.path.join(tmp, "face.vrm"))
    assert rep.get("kind") == "vrm" and rep["summary"].startswith("5 of 5"), "face.vrm report: %s" % rep
    drawn = drives(driver, 2.0)
    r = pearson([a for a, _ in drawn], [v for _, v in drawn])
    spread = max(a for a, _ in drawn) - min(a for a, _ in drawn) if drawn else 0
    print("head: face.vrm (VRM 1.0): %s; its aa expression vs received aa r %.4f over %d drawn frames (aa range %.2f)"
          % (rep["summary"], r, len(drawn), spread))
    assert len(drawn) >= 20 and spread > 0.2 and r >= 0.99, "face.vrm aa r %.4f over %d frames, range %.2f" % (r, len(drawn), spread)
    # the other through a drop event, the path a dragged file takes
    rep = load_avatar(driver, os.path.join(tmp, "none.glb"), drop=True)
    text = driver.find_element("id", "avatar-report").text
    assert rep.get("summary") == "0 of 12 names" and len(rep["missing"]) == 12, "none.glb report: %s" % rep
    assert "0 of 12 names" in text and "jawOpen" in text, "none.glb shown as: %s" % text
    print("head: none.glb (dropped): %s" % text[:90])
    driver.find_element("id", "own-head").click()
    assert driver.execute_script("return window.sf.head.target.kind") == "head"

# The far end of the call: the decoded video drawn at each of its frames, the received audio's level.
PROBE = r"""
const done = arguments[arguments.length - 1], seconds = arguments[0];
(async () => {
  const { loopbackCall } = await import("./call.js");
  const call = await loopbackCall(window.sf.camera());
  const v = document.createElement("video");
  v.muted = false; v.playsInline = true; v.srcObject = call.remote;  // playing: the receiver then syncs video to the audio it plays
  document.body.appendChild(v);
  await v.play();
  const rect = window.sf.head.mouthRect(), W0 = window.sf.head.canvas.width, H0 = window.sf.head.canvas.height;
  const c = document.createElement("canvas"), g = c.getContext("2d", { willReadFrequently: true });
  const video = [], audio = [];
  const onFrame = (now, meta) => {
    const w = meta.width, h = meta.height;
    if (c.width !== w) { c.width = w; c.height = h; }
    g.drawImage(v, 0, 0, w, h);
    const x0 = Math.round(rect.x * w / W0), y0 = Math.round(rect.y * h / H0), bw = Math.round(rect.w * w / W0), bh = Math.round(rect.h * h / H0);
    const px = g.getImageData(x0, y0, bw, bh).data;
    let dark = 0;
    for (let i = 0; i < px.length; i += 4) if (0.299 * px[i] + 0.587 * px[i + 1] + 0.114 * px[i + 2] < 70) dark++;
    video.push([meta.presentationTime, dark / (bw * bh), w, h, meta.expectedDisplayTime]);
    v.requestVideoFrameCallback(onFrame);
  };
  v.requestVideoFrameCallback(onFrame);
  const actx = new AudioContext({ sampleRate: 48000 });
  const code = `registerProcessor("level", class extends AudioWorkletProcessor {
    process(inputs) { const x = inputs[0][0]; if (x) { let s = 0; for (const y of x) s += y * y;
      this.port.postMessage([currentTime, Math.sqrt(s / x.length)]); } return true; } });`;
  await actx.audioWorklet.addModule(URL.createObjectURL(new Blob([code], { type: "text/javascript" })));
  const level = new AudioWorkletNode(actx, "level");
  const mute = actx.createGain(); mute.gain.value = 0;
  actx.createMediaStreamSource(call.remote).connect(level).connect(mute).connect(actx.destination);
  level.port.onmessage = (e) => {
    const ts = actx.getOutputTimestamp();  // when the block at context time t is heard
    const heard = ts.performanceTime + 1000 * (e.data[0] - ts.contextTime);
    audio.push([heard - 1000 * actx.outputLatency, e.data[1], heard]);
  };
  let raf = 0; const countRaf = () => { raf++; if (!stop) requestAnimationFrame(countRaf); }; let stop = false;
  requestAnimationFrame(countRaf);
  const drawn0 = window.sf.head.log.length, t0 = performance.now();
  await new Promise((r) => setTimeout(r, seconds * 1000));
  stop = true;
  const secs = (performance.now() - t0) / 1000;
  const stats = { raf_hz: raf / secs, head_draws_hz: (window.sf.head.log.length - drawn0) / secs };
  for (const r of (await call.sender.getStats()).values())
    if (r.type === "outbound-rtp" && r.kind === "video") Object.assign(stats, { sent_frames: r.framesSent, encoded: r.framesEncoded, limit: r.qualityLimitationReason, enc_ms: 1000 * r.totalEncodeTime / Math.max(1, r.framesEncoded) });
    else if (r.type === "media-source" && r.kind === "video") stats.source_frames = r.frames;
  stats.rx_base_ms = 1000 * actx.baseLatency; stats.rx_out_ms = 1000 * actx.outputLatency;
  for (const r of (await call.receiver.getStats()).values())
    if (r.type === "inbound-rtp") stats["rx_" + r.kind + "_jb_ms"] = 1000 * r.jitterBufferDelay / Math.max(1, r.jitterBufferEmittedCount);
  stats.tx_base_ms = 1000 * window.sf.ctxLatency[0]; stats.tx_out_ms = 1000 * window.sf.ctxLatency[1];
  call.close(); actx.close();
  done({ video, audio, delay: window.sf.avDelayMs, lag: window.sf.avLag, stats });
})().catch((e) => done({ error: String(e && e.stack || e) }));
"""

def offsets(video, audio, rest_ms=250, after_ms=600):
    """Per burst: the audio's onset (level above a tenth of the loudest after 300 ms below) to the
    mouth half open (dark share half-way from its rest before the onset to its peak after). rest_ms and
    after_ms: the windows before and after the onset, wide enough for 3 and 6 received frames."""
    peak = max(a[1] for a in audio)
    onsets, quiet_since = [], None
    for t, l, *_ in audio:
        if l < 0.1 * peak:
            if quiet_since is None: quiet_since = t
        else:
            if quiet_since is not None and t - quiet_since > 300: onsets.append(t)
            quiet_since = None
    out = []
    for o in onsets:
        rest = [s for t, s, *_ in video if o - 50 - rest_ms <= t <= o - 50]
        after = [(t, s) for t, s, *_ in video if o - 100 <= t <= o - 100 + after_ms]
        if len(rest) < 3 or len(after) < 6: continue
        base = statistics.median(rest)
        top = max(s for _, s in after)
        if top - base < 0.05: continue  # the mouth did not open on this burst
        half = base + 0.5 * (top - base)
        for (t0, s0), (t1, s1) in zip(after, after[1:]):
            if s0 < half <= s1:
                out.append(t0 + (t1 - t0) * (half - s0) / (s1 - s0) - o); break
    return onsets, out

def pctl(xs, q):
    xs = sorted(xs); return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]

def call_windows(draw_hz):
    """The windows before and after each onset (ms) that hold 3 and 6 received frames at draw_hz (the
    camera sends at most 30 a second), and the burst train's period (s) that fits them."""
    frame_ms = 1000 / min(draw_hz, 30)
    windows = (max(250, 3.5 * frame_ms), max(600, 7 * frame_ms))
    return windows, max(1.2, (windows[0] + windows[1]) / 1000 + 0.35)

def call(port, trainwav, starts, query, label, windows):
    """One call in one page; the per-burst offsets at the far end, at the moments each is handed on
    (the video frame to the compositor, the audio block to the audio graph) and as perceived (the
    frame's expected display time, the block's output time: this includes headless Chromium's
    fixed 30 ms output latency)."""
    driver = chromium(fake_wav=trainwav, window=(1400, 950), console=True)
    try:
        open_page(driver, port, query, 30, 20)  # frames drawn before the camera: the page's lag is measured
        res = driver.execute_async_script(PROBE, starts[-1] + 1.0)
        assert not res.get("error"), "call: %s" % res.get("error")
        video, audio = res["video"], res["audio"]
        assert len(video) > 100 and len(audio) > 1000, "call: %d video frames, %d audio blocks received" % (len(video), len(audio))
        fps = (len(video) - 1) / ((video[-1][0] - video[0][0]) / 1000)
        st = res["stats"]
        print("head: call%s: %d video frames received (%.1f fps, %dx%d; the canvas drawn at %.0f Hz), %d audio blocks; audio delayed %.1f ms; "
              "far end's jitter buffers: audio %.1f ms, video %.1f ms"
              % (label, len(video), fps, video[-1][2], video[-1][3], st["head_draws_hz"], len(audio), res["delay"],
                 st.get("rx_audio_jb_ms", -1), st.get("rx_video_jb_ms", -1)))
        shares = [v[1] for v in video]
        assert max(shares) - min(shares) > 0.1, "call%s: the received mouth box's dark share spans %.3f only" % (label, max(shares) - min(shares))
        onsets, off = offsets(video, audio, *windows)
        _, seen = offsets([[v[4], v[1]] for v in video], [[a[2], a[1]] for a in audio], *windows)
        assert len(off) >= 0.75 * len(starts), "call%s: the mouth opened on %d of %d bursts" % (label, len(off), len(starts))
        ab = [abs(x) for x in off]
        print("head: call%s: audio onset to mouth half open, handed on: median %+.1f ms, p90 of |offset| %.1f ms over %d bursts (%s)"
              % (label, statistics.median(off), pctl(ab, 0.9), len(off), " ".join("%+.0f" % x for x in sorted(off))))
        if seen:
            print("head: call%s: the same as perceived (display time, output time): median %+.1f ms, p90 of |offset| %.1f ms"
                  % (label, statistics.median(seen), pctl([abs(x) for x in seen], 0.9)))
        severe = [l for l in driver.get_log("browser") if l["level"] == "SEVERE"]
        assert not severe, "call: console errors: %s" % severe
        return {"median": statistics.median(off), "p90": pctl(ab, 0.9), "delay": res["delay"], "interval_ms": 1000 / fps,
                "jb_ms": st.get("rx_audio_jb_ms", 0) - st.get("rx_video_jb_ms", 0), "draw_hz": st["head_draws_hz"],
                "lag": res.get("lag")}
    finally:
        driver.quit()

def main():
    global REPO
    ap = argparse.ArgumentParser()
    ap.add_argument("repo"); ap.add_argument("wav"); ap.add_argument("--screenshot")
    args = ap.parse_args()
    REPO = os.path.abspath(args.repo)
    for f in ("web/vendor/three.module.js", "js/dist/speechface.wasm"):
        if not os.path.exists(os.path.join(REPO, f)):
            skip("head: %s is missing (scripts/web-deps.sh, scripts/build-wasm.sh)" % f)
    tmp = tempfile.mkdtemp(prefix="sf-head-")
    mic = os.path.join(tmp, "mic48k.wav")
    # the utterance four times over: speech plays on while the avatars load and are checked
    subprocess.run(["sox", args.wav, args.wav, args.wav, args.wav, "-r", "48000", "-b", "16", mic], check=True, stderr=subprocess.DEVNULL)
    passed = 0
    with static_server(REPO) as port:
        try:
            driver = chromium(fake_wav=mic, window=(1400, 950), console=True)
        except Exception as e:
            skip("head: Chromium could not start: %s" % str(e).splitlines()[0])
        try:
            open_page(driver, port, "", 20, 20)
            avatars(driver, port, tmp)
            passed += 1
            # the own head over the utterance: how fast this machine draws it (the call's windows follow)
            n0, t0 = driver.execute_script("return window.sf.head.log.length"), time.time()
            time.sleep(3)
            draw_hz = (driver.execute_script("return window.sf.head.log.length") - n0) / (time.time() - t0)
            # open and closed frames look plainly different
            k_open, _, jaw, share = head_open_closed(driver)
            print("head: own head: jawOpen %.2f vs %.2f: %.1f %% of the mouth box's pixels differ" % (jaw[0], jaw[1], 100 * share))
            assert share > 0.15, "open and closed mouths differ in %.1f %% of the mouth box only" % (100 * share)
            if args.screenshot:
                save_page(driver, k_open, args.screenshot)
                print("head: screenshot %s" % args.screenshot)
            n = check_console(driver, port)
            print("head: no console errors; %d requests, all to 127.0.0.1:%d" % (n, port))
            passed += 1
        finally:
            driver.quit()
        # The call needs received frames around each burst: 3 before its onset, 6 after. At the draw rate
        # measured above (a slow machine's software WebGL: 6-25 Hz; 40-60 elsewhere) the windows and the
        # train's period widen to hold them; below 4 Hz the check cannot mean anything here, and says so.
        if draw_hz < 4:
            raise AssertionError("this machine draws the head at %.1f Hz: the call check needs 4 Hz or more (the machine, not the code)" % draw_hz)
        windows, period_s = call_windows(draw_hz)
        trainwav = os.path.join(tmp, "bursts48k.wav")
        starts = burst_train(args.wav, trainwav, tmp, period_s=period_s)
        print("head: the head drawn at %.1f Hz: windows %.0f ms before and %.0f ms after each onset, bursts every %.2f s" % (draw_hz, windows[0], windows[1], period_s))
        c0 = call(port, trainwav, starts, "&av_delay_ms=0", " without the delay", windows)
        c1 = call(port, trainwav, starts, "", "", windows)
        # What is asserted: the camera's delay is the engine's lag plus the page's own, measured, less one
        # packet, and it delays the voice by that much (the far end's median offset moves by it, within a
        # received frame interval and the two calls' difference in jitter buffers, which adapt by run:
        # 26-40 ms of audio seen). How close the two then are, and the p90, depend on the machine's speed:
        # bench/call.py measures them.
        lag = c1["lag"]
        assert lag and lag["pageMs"] > 0 and abs(c1["delay"] - max(0, lag["engineMs"] + lag["pageMs"] - lag["packetMs"])) < 0.01, \
            "call: the delay %.1f ms is not the engine's lag + the page's measured lag - a packet: %s" % (c1["delay"], lag)
        def verdict(c0, c1):
            moved, slack = c0["median"] - c1["median"], max(c0["interval_ms"], c1["interval_ms"]) + abs(c1["jb_ms"] - c0["jb_ms"])
            return moved, slack, abs(moved - c1["delay"]) <= slack
        moved, slack, ok = verdict(c0, c1)
        if not ok:
            print("head: [RETRY] call: the median moved %.1f ms for a delay of %.1f ms (tolerance %.1f ms); calling again"
                  % (moved, c1["delay"], slack))
            c1 = call(port, trainwav, starts, "", " (again)", windows)
            moved, slack, ok = verdict(c0, c1)
        print("head: the delay of %.1f ms (engine %s ms + page %s ms - one 20 ms packet) moved the far end's median offset by %.1f ms, "
              "from %+.1f to %+.1f ms (tolerance %.1f ms: a received frame interval + the jitter buffers' change)"
              % (c1["delay"], "%.1f" % c1["lag"]["engineMs"] if c1["lag"] else "?", "%.1f" % c1["lag"]["pageMs"] if c1["lag"] else "?",
                 moved, c0["median"], c1["median"], slack))
        assert ok, "call: the median moved %.1f ms for a delay of %.1f ms (within %.1f ms)" % (moved, c1["delay"], slack)
        passed += 1
    print("head: %d passed, 0 failed" % passed)
    return 0

if __name__ == "__main__":
    try:
        sys.exit(main())
    except AssertionError as e:
        print("head: FAIL: %s" % e); print("head: 0 passed, 1 failed"); sys.exit(1)
