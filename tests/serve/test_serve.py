#!/usr/bin/python3
"""`speechface serve` from outside, through a real WebSocket client (python3-websockets):

  frames     a real utterance streamed over /stream at 16, 44.1 and 48 kHz (f32le and s16le) gives
             frames equal to `speechface live --input` of that file, byte for byte in points, PCs and
             controls; every message validates against docs/protocol.schema.json
  binary     "frames": "binary": the messages read by the schema's stated layout give the same frames
             to f32 precision, several frames a message when they wait behind a write; the JS
             package's reader (js/src/frames.js, under Node) reads them the same
  http       /healthz, /metrics (the names other tools depend on), / (the viewer), 404
  token      --token: 401 without it (HTTP and WebSocket), accepted as ?token= and as a bearer header;
             /healthz never needs it
  origin     same-origin by default: a foreign Origin (and "null") gets 403 on /stream and /frames, a
             rebinding Host 421 on /, /metrics and /stream; no Origin and the server's own origin (by
             localhost and by 127.0.0.1) are accepted; --allow-origin (twice) lets exactly those in;
             every refusal counted in speechface_rejected_total{reason} and logged, a flood of them
             logged at most 10 lines per 10 s
  bad input  malformed hello, binary before hello, a rate outside 8-192 kHz, an unknown field, text
             where audio was expected, an odd s16le byte count, audio after the end, an oversize message:
             each an {"error"} message and its close code, and the server keeps serving others
  flood      audio at 20x real time: dropped and counted, the stream completes
  slow       a client that stops reading loses frames (counted) while another stream is exact
  disconnect mid-stream: the stream is closed, streams_open returns to 0
  capacity   --max-streams 2: the third upgrade gets 503
  cycles     1000 connect/hello/audio/disconnect cycles: RSS flat afterwards
  sigterm    SIGTERM mid-stream: the client gets its last frames, an end message and close 1001

usage: test_serve.py SPEECHFACE_CLI DATA_DIR       prints 'serve: N passed, M failed'
SF_ONLY=name runs the tests whose name contains it; SF_STOP_SIGNAL=INT stops the server with SIGINT
instead of SIGTERM (Windows' graceful stop is the console's Ctrl+C, which Wine makes of SIGINT; its
SIGTERM ends a process at once, as Windows' TerminateProcess does: tests/windows/test_windows.sh).
"""
import asyncio, json, os, signal, socket, struct, subprocess, sys, tempfile, time, traceback, urllib.request, urllib.error, wave

import jsonschema
import websockets

CLI, DATA = sys.argv[1], sys.argv[2]
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
SCHEMA = json.load(open(os.path.join(ROOT, "docs", "protocol.schema.json")))
TMP = tempfile.mkdtemp(prefix="sf-serve-")
WAV16 = os.path.join(DATA, "stem-e2va", "audio", "CXYFNE11.wav")


STOP = signal.SIGINT if os.environ.get("SF_STOP_SIGNAL") == "INT" else signal.SIGTERM


def free_port():
    s = socket.socket(); s.bind(("127.0.0.1", 0)); p = s.getsockname()[1]; s.close(); return p


class Server:
    def __init__(self, *extra):
        self.port = free_port()
        self.log = os.path.join(TMP, "serve-%d.log" % self.port)
        self.p = subprocess.Popen([CLI, "serve", "--listen", "127.0.0.1:%d" % self.port] + list(extra), stderr=open(self.log, "w"))
        for _ in range(200):
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close(); return
            except OSError:
                time.sleep(0.05)
        raise AssertionError("server did not start: " + open(self.log).read())

    def url(self, path="/stream"): return "ws://127.0.0.1:%d%s" % (self.port, path)

    def http(self, path, headers=None):
        req = urllib.request.Request("http://127.0.0.1:%d%s" % (self.port, path), headers=headers or {})
        try:
            with urllib.request.urlopen(req, timeout=5) as r: return r.status, r.read().decode()
        except urllib.error.HTTPError as e:
            return e.code, e.read().decode()

    def metric(self, name):
        for line in self.http("/metrics")[1].splitlines():
            if line.startswith(name + " "): return float(line.split()[1])
        raise AssertionError("metric %s missing" % name)

    def rss_kb(self):
        for line in open("/proc/%d/status" % self.p.pid):
            if line.startswith("VmRSS:"): return int(line.split()[1])

    def stop(self, sig=STOP):
        if self.p.poll() is None:
            self.p.send_signal(sig)
            try: self.p.wait(timeout=15)
            except subprocess.TimeoutExpired: self.p.kill(); raise AssertionError("server did not stop on %s" % sig.name)
        return self.p.returncode

    def __enter__(self): return self
    def __exit__(self, *a):
        if self.p.poll() is None: self.p.kill(); self.p.wait()


def wav_payload(path, fmt):
    w = wave.open(path); n, ch, rate = w.getnframes(), w.getnchannels(), w.getframerate()
    pcm = w.readframes(n)
    if fmt == "s16le": return pcm, rate, ch, 2
    ints = struct.unpack("<%dh" % (n * ch), pcm)
    return struct.pack("<%df" % (n * ch), *[v / 32768.0 for v in ints]), rate, ch, 4


def validate(msg):
    jsonschema.validate(msg, SCHEMA)


async def stream(url, payload, rate, ch, width, fmt="f32le", speed=3.0, block=4800, controls="arkit", read=True, hello=None, **kw):
    """Hello (with `hello`'s fields added), audio paced at speed x real time, end; returns (messages,
    close code, close reason)."""
    msgs = []
    async with websockets.connect(url, max_size=None, **kw) as ws:
        await ws.send(json.dumps({"sample_rate": rate, "format": fmt, "channels": ch, "controls": controls, **(hello or {})}))

        async def sender():
            t0 = time.monotonic(); step = block * ch * width
            for i in range(0, len(payload), step):
                await ws.send(payload[i:i + step])
                if speed > 0: await asyncio.sleep(max(0.0, t0 + (i + step) / (ch * width) / rate / speed - time.monotonic()))
            await ws.send(json.dumps({"end": True}))

        task = asyncio.create_task(sender())
        try:
            async for m in ws: msgs.append(json.loads(m) if isinstance(m, str) else m)  # binary frames stay bytes
        except websockets.ConnectionClosed:
            pass
        try: await task
        except websockets.ConnectionClosed: pass
        return msgs, ws.close_code, ws.close_reason


async def bad(url, first, then=None, **kw):
    """Sends `first` (and then `then`), returns (messages, close code, reason) as the server closes."""
    msgs = []
    async with websockets.connect(url, max_size=None, **kw) as ws:
        await ws.send(first)
        if then is not None:
            msgs.append(json.loads(await ws.recv()))  # the hello
            for t in (then if isinstance(then, list) else [then]): await ws.send(t)
        try:
            async for m in ws: msgs.append(json.loads(m))
        except websockets.ConnectionClosed:
            pass
        return msgs, ws.close_code, ws.close_reason


def live_frames(path, *flags):
    out = os.path.join(TMP, "live-%s%s.jsonl" % (os.path.basename(path), "".join(flags)))
    subprocess.run([CLI, "live", "--quiet", "--input", path, "--sink", "jsonl", "--out", out, *flags], check=True)
    return [json.loads(l) for l in open(out)]


def same_frames(a, b, what):
    assert len(a) == len(b), "%s: %d frames over WebSocket, %d from live --input" % (what, len(a), len(b))
    for x, y in zip(a, b):
        for k in ("frame", "pose_time_s", "points", "pcs", "aperture_mm", "blendshapes", "visemes", "speech", "energy_db"):
            assert x.get(k) == y.get(k), "%s: frame %d differs in %s" % (what, x["frame"], k)


def decode_binary(data, hello):
    """One binary frame message -> frames as the JSON form has them, read by the layout the schema
    states (docs/protocol.schema.json, $defs.binary_frames), not by the server's code."""
    lay = SCHEMA["$defs"]["binary_frames"]
    code = {"u8": "B", "u16": "H", "u32": "I", "i64": "q", "f32": "f", "f64": "d"}
    head = "<" + "".join(code[f[1]] for f in lay["x-header"])
    magic, n, record_bytes = struct.unpack_from(head, data, 0)
    assert magic == lay["x-header"][0][2], "binary frames: magic %#x" % magic
    at = struct.calcsize(head)
    assert len(data) == at + n * record_bytes, "binary frames: %d bytes for %d records of %d" % (len(data), n, record_bytes)
    rec = "<" + "".join(code[t] for _, t in lay["x-record"])
    out = []
    for i in range(n):
        p = at + i * record_bytes
        v = dict(zip([k for k, _ in lay["x-record"]], struct.unpack_from(rec, data, p)))
        q = p + struct.calcsize(rec)
        arr = {}
        for name, t, count in lay["x-arrays"]:
            arr[name] = list(struct.unpack_from("<%d%s" % (v[count], code[t]), data, q)); q += 4 * v[count]
        assert q == p + record_bytes, "binary frames: record of %d bytes, fields end at %d" % (record_bytes, q - p)
        f = {k: v[k] for k in ("frame", "pose_time_s", "capture_time_s", "pose_capture_time_s", "emit_time_s", "energy_db")}
        f.update(speech=bool(v["flags"] & 1), aperture_mm=None if v["aperture_mm"] != v["aperture_mm"] else v["aperture_mm"],
                 pcs=arr["pcs"], points=dict(zip(hello["points"], arr["points"])))
        if v["flags"] & 2:
            f["blendshapes"] = dict(zip(hello["blendshapes"], arr["blendshapes"])); f["visemes"] = dict(zip(hello["visemes"], arr["visemes"]))
        out.append((f, n))
    return out


def close_frames(a, b, what):
    """Binary (f32) against JSON frames: exact indices and speech flags; times and values within the
    JSON's printed precision plus f32 rounding."""
    assert len(a) == len(b), "%s: %d frames, %d from live --input" % (what, len(a), len(b))
    def near(x, y, tol, key):
        assert abs(x - y) <= tol + 1e-6 * abs(y), "%s: frame %d %s %r vs %r" % (what, f["frame"], key, x, y)
    for f, g in zip(a, b):
        for k in ("frame", "speech"):
            assert f[k] == g[k], "%s: frame %d differs in %s" % (what, g["frame"], k)
        near(f["pose_time_s"], g["pose_time_s"], 5e-7, "pose_time_s")  # JSON prints %.6f
        near(f["energy_db"], g["energy_db"], 0.0051, "energy_db")
        near(f["aperture_mm"], g["aperture_mm"], 6e-5, "aperture_mm")
        for x, y in zip(f["pcs"], g["pcs"]): near(x, y, 6e-6 * max(1.0, abs(y)), "pcs")
        for key in ("points", "blendshapes", "visemes"):
            assert list(f[key]) == list(g[key]), "%s: %s names %s vs %s" % (what, key, list(f[key]), list(g[key]))
            for name in g[key]: near(f[key][name], g[key][name], 6e-5, key + "." + name)


# ------------------------------------------------------------------ tests
def test_frames():
    wavs = {16000: WAV16}
    for r in (44100, 48000):
        wavs[r] = os.path.join(TMP, "in%d.wav" % r)
        subprocess.run(["sox", WAV16, "-r", str(r), "-b", "16", wavs[r]], check=True, stderr=subprocess.DEVNULL)
    with Server() as s:
        for rate, path in sorted(wavs.items()):
            ref = live_frames(path)
            for fmt in ("f32le", "s16le"):
                payload, r, ch, width = wav_payload(path, fmt)
                msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, fmt))
                assert code == 1000, "close code %s" % code
                for m in msgs: validate(m)
                assert "hello" in msgs[0] and "end" in msgs[-1], (msgs[0].keys(), msgs[-1].keys())
                h = msgs[0]["hello"]
                assert h["sample_rate"] == rate and h["points"][0] == "UL_x" and "jawOpen" in h["blendshapes"], h
                frames = [m for m in msgs if "frame" in m]
                same_frames(frames, ref, "%d Hz %s" % (rate, fmt))
                assert msgs[-1]["end"]["frames"] == len(frames) and msgs[-1]["end"]["audio_blocks_dropped"] == 0, msgs[-1]
            print("  frames: %d Hz f32le and s16le == live --input (%d frames)" % (rate, len(ref)))
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        for controls, key, names in (("vrm0", "visemes", ["A", "I", "U", "E", "O"]), ("vrm1", "visemes", ["aa", "ih", "ou", "ee", "oh"])):
            msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, controls=controls, speed=4))
            f = [m for m in msgs if "frame" in m][50]
            validate(f)
            assert sorted(f[key]) == sorted(names) and not f["blendshapes"], f
        msgs, _, _ = asyncio.run(stream(s.url(), payload, r, ch, width, controls="none", speed=4))
        f = [m for m in msgs if "frame" in m][50]
        assert "blendshapes" not in f and "visemes" not in f, f
        # "low_latency": the preset, as live --low-latency has it: the same frames, a budget one frame
        # and 5 ms (the 20 ms twin's half window) below the default's
        payload, r, ch, width = wav_payload(wavs[48000], "f32le")
        default_hello = asyncio.run(stream(s.url(), payload, r, ch, width, speed=0))[0][0]["hello"]
        msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, speed=4, hello={"low_latency": True}))
        assert code == 1000, code
        h = msgs[0]["hello"]
        validate(msgs[0])
        assert h["low_latency"] is True and h["window_ms"] == 20 and h["smoother_delay_frames"] == 1 and "low-latency" in h["model"], h
        assert default_hello["low_latency"] is False and default_hello["window_ms"] == 30, default_hello
        assert abs(default_hello["latency_budget_ms"] - h["latency_budget_ms"] - (1000 / 60 + 5)) < 1.5, (default_hello, h)
        same_frames([m for m in msgs if "frame" in m], live_frames(wavs[48000], "--low-latency"), "48 kHz low_latency")
        print("  low_latency: 48 kHz == live --input --low-latency; budget %.1f ms against %.1f" % (h["latency_budget_ms"], default_hello["latency_budget_ms"]))
        msgs, code, reason = asyncio.run(bad(s.url(), json.dumps({"sample_rate": 16000, "low_latency": "yes"})))
        assert code == 1008 and "low_latency must be true or false" in reason, (code, reason)
        assert s.stop() == 0


def test_binary_frames():
    path = os.path.join(TMP, "bin48k.wav")
    subprocess.run(["sox", WAV16, "-r", "48000", "-b", "16", path], check=True, stderr=subprocess.DEVNULL)
    ref = live_frames(path)
    with Server() as s:
        payload, r, ch, width = wav_payload(path, "s16le")
        msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, "s16le", hello={"frames": "binary"}))
        assert code == 1000, code
        texts = [m for m in msgs if not isinstance(m, bytes)]
        for m in texts: validate(m)
        assert [list(m)[0] for m in texts] == ["hello", "end"], texts
        h = texts[0]["hello"]
        assert h["frames"] == "binary", h
        got = [x for m in msgs if isinstance(m, bytes) for x in decode_binary(m, h)]
        frames = [f for f, _ in got]
        for f in frames[:5] + frames[-5:]: validate(f)  # each decoded frame is a valid JSON frame
        close_frames(frames, ref, "48 kHz s16le binary")
        # 100 ms messages complete 6 frames at once: those behind the first one's write go in one message
        most = max(n for _, n in got)
        assert most > 1, "every binary message held one frame"
        assert texts[1]["end"]["frames"] == len(frames), texts[1]
        # The JS package's reader (js/src/frames.js, the viewer's too) under Node gives the same frames.
        bins = [m for m in msgs if isinstance(m, bytes)]
        multi = next(m for m in bins if struct.unpack_from("<H", m, 4)[0] > 1)
        blob = os.path.join(TMP, "frames.bin"); open(blob, "wb").write(multi)
        js = ("import('%s').then((m) => { const b = require('fs').readFileSync('%s'); "
              "console.log(JSON.stringify(m.decodeFrames(b.buffer.slice(b.byteOffset, b.byteOffset + b.length), %s))); })"
              % (os.path.join(ROOT, "js", "src", "frames.js"), blob, json.dumps(h)))
        node = json.loads(subprocess.run(["node", "-e", js], capture_output=True, text=True, check=True).stdout)
        mine = [f for f, _ in decode_binary(multi, h)]
        assert node == mine, "js/src/frames.js reads the message differently: %s vs %s" % (node[0], mine[0])
        json_bytes = len(json.dumps(ref[len(ref) // 2], separators=(",", ":")))
        print("  binary frames: 48 kHz == live --input to f32 (%d frames, up to %d a message; %d bytes a record against %d of JSON)"
              % (len(frames), most, struct.unpack_from("<H", [m for m in msgs if isinstance(m, bytes)][0], 6)[0], json_bytes))
        msgs, code, reason = asyncio.run(bad(s.url(), json.dumps({"sample_rate": 16000, "frames": "xml"})))
        assert code == 1008 and "frames must be" in reason, (code, reason)
        assert s.stop() == 0


def test_http():
    with Server() as s:
        assert s.http("/healthz") == (200, "ok\n")
        code, body = s.http("/")
        assert code == 200 and "<canvas" in body, code
        assert s.http("/app.js")[0] == 200 and s.http("/worklet.js")[0] == 200
        assert s.http("/nope")[0] == 404 and s.http("/../../etc/passwd")[0] == 404
        code, m = s.http("/metrics")
        assert code == 200
        for name in ("speechface_streams_open", "speechface_streams_total", "speechface_frames_total", "speechface_frames_dropped_total",
                     "speechface_audio_blocks_dropped_total", "speechface_capture_to_emit_seconds_bucket{le=\"+Inf\"}",
                     "speechface_capture_to_emit_seconds_count", "# TYPE speechface_capture_to_emit_seconds histogram",
                     "# TYPE speechface_streams_open gauge", "# TYPE speechface_frames_total counter"):
            assert name in m, name
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        asyncio.run(stream(s.url(), payload, r, ch, width, speed=4))
        time.sleep(0.2)
        assert s.metric("speechface_streams_total") == 1 and s.metric("speechface_frames_total") >= 170
        assert s.metric("speechface_capture_to_emit_seconds_count") >= 170
        assert s.metric("speechface_streams_open") == 0


def test_token_and_origin():
    with Server("--token", "s3cret", "--allow-origin", "http://good.example") as s:
        assert s.http("/healthz")[0] == 200
        assert s.http("/")[0] == 401 and s.http("/metrics")[0] == 401
        assert s.http("/metrics?token=s3cret")[0] == 200
        assert s.http("/metrics", {"Authorization": "Bearer s3cret"})[0] == 200
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        for url, kw, want in ((s.url(), {}, 401), (s.url("/stream?token=wrong"), {}, 401),
                              (s.url("/stream?token=s3cret"), {"origin": "http://evil.example"}, 403)):
            try:
                asyncio.run(stream(url, payload[:4000], r, ch, width, **kw)); raise AssertionError("accepted %s" % url)
            except websockets.InvalidStatusCode as e:
                assert e.status_code == want, (url, e.status_code)
        msgs, code, _ = asyncio.run(stream(s.url("/stream?token=s3cret"), payload, r, ch, width, speed=4, origin="http://good.example"))
        assert code == 1000 and len(msgs) > 170
        msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, speed=4, extra_headers={"Authorization": "Bearer s3cret"}))
        assert code == 1000


def raw_request(port, path, headers, upgrade=False):
    """One HTTP request with exactly these headers (no client library adds or fixes any); returns
    (status, body) of the answer, the body read only for non-101 answers."""
    lines = ["GET %s HTTP/1.1" % path]
    if upgrade:
        lines += ["Upgrade: websocket", "Connection: Upgrade", "Sec-WebSocket-Version: 13", "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ=="]
    lines += ["%s: %s" % kv for kv in headers.items()]
    with socket.create_connection(("127.0.0.1", port), timeout=5) as c:
        c.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = c.recv(4096)
            if not chunk: break
            data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        status = int(head.split(b" ")[1])
        if status == 101: return status, ""
        n = next((int(l.split(b":")[1]) for l in head.split(b"\r\n") if l.lower().startswith(b"content-length:")), 0)
        while len(body) < n:
            chunk = c.recv(4096)
            if not chunk: break
            body += chunk
        return status, body.decode()


def rejected(s, reason):
    return s.metric('speechface_rejected_total{reason="%s"}' % reason)


def test_origin_and_host():
    with Server() as s:
        own = "127.0.0.1:%d" % s.port
        # a foreign Origin, and "null", on /stream: 403 naming the flag; /frames checks the origin first too
        for path in ("/stream", "/frames?source=mic"):
            for origin in ("http://evil.example", "null", "http://127.0.0.1:%d" % (s.port + 1), "https://127.0.0.1:%d" % s.port):
                code, body = raw_request(s.port, path, {"Host": own, "Origin": origin}, upgrade=True)
                assert code == 403 and "--allow-origin" in body, (path, origin, code, body)
        assert rejected(s, "origin") == 8, rejected(s, "origin")
        # a rebinding Host on /, /metrics and /stream: 421
        for path, up in (("/", False), ("/metrics", False), ("/stream", True), ("/app.js", False)):
            code, body = raw_request(s.port, path, {"Host": "evil.example:%d" % s.port}, upgrade=up)
            assert code == 421 and "--allow-host evil.example " in body, (path, code, body)
        assert raw_request(s.port, "/healthz", {"Host": "evil.example"})[0] == 200  # tells nothing: exempt
        assert rejected(s, "host") == 4 and rejected(s, "token") == 0
        # accepted: no Origin (native clients), the server's own origin by both names, its Host by every own name
        assert raw_request(s.port, "/stream", {"Host": own}, upgrade=True)[0] == 101
        for name in ("127.0.0.1", "localhost", "LOCALHOST."):
            hp = "%s:%d" % (name, s.port)
            assert raw_request(s.port, "/stream", {"Host": hp, "Origin": "http://%s" % hp}, upgrade=True)[0] == 101, name
            assert raw_request(s.port, "/metrics", {"Host": hp})[0] == 200, name
        assert raw_request(s.port, "/", {"Host": "[::1]:%d" % s.port, "Origin": "http://[::1]:%d" % s.port})[0] == 200
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, speed=4, origin="http://localhost:%d" % s.port))
        assert code == 1000 and len([m for m in msgs if "frame" in m]) == 179
        try:
            asyncio.run(stream(s.url(), payload[:4000], r, ch, width, origin="http://evil.example")); raise AssertionError("evil origin accepted")
        except websockets.InvalidStatusCode as e:
            assert e.status_code == 403, e.status_code
        # a flood of refusals: all counted, the log stays short
        before = rejected(s, "origin")
        for _ in range(200):
            raw_request(s.port, "/stream", {"Host": own, "Origin": "http://evil.example"}, upgrade=True)
        assert rejected(s, "origin") == before + 200
        logged = [l for l in open(s.log) if l.startswith("serve: refused")]
        assert 10 <= len(logged) <= 20, "%d refusal lines logged" % len(logged)
        assert "origin 'http://evil.example'" in open(s.log).read()
    with Server("--allow-origin", "https://app.example", "--allow-origin", "http://localhost:3000", "--allow-host", "feeds.example") as s:
        own = "127.0.0.1:%d" % s.port
        for origin, want in (("https://app.example", 101), ("http://localhost:3000", 101), ("http://app.example", 403),
                             ("https://other.example", 403), ("http://localhost:3001", 403)):
            assert raw_request(s.port, "/stream", {"Host": own, "Origin": origin}, upgrade=True)[0] == want, origin
        fh = "feeds.example:%d" % s.port
        assert raw_request(s.port, "/metrics", {"Host": fh})[0] == 200
        assert raw_request(s.port, "/stream", {"Host": fh, "Origin": "http://" + fh}, upgrade=True)[0] == 101  # the viewer by that name
        assert raw_request(s.port, "/metrics", {"Host": "evil.example:%d" % s.port})[0] == 421
        startup = open(s.log).read()
        assert "https://app.example" in startup and "http://localhost:3000" in startup, startup
    with Server("--allow-origin", "*", "--allow-host", "*") as s:
        assert raw_request(s.port, "/stream", {"Host": "evil.example", "Origin": "null"}, upgrade=True)[0] == 101
        log = open(s.log).read()
        assert log.count("warning: --allow-origin '*'") == 1 and log.count("warning: --allow-host '*'") == 1, log
    print("  origin/host: foreign Origin and null 403, rebinding Host 421, own origins and no Origin accepted, each refusal counted")


def test_bad_input():
    with Server("--max-message-bytes", "65536") as s:
        hello = json.dumps({"sample_rate": 16000, "format": "s16le"})
        cases = [
            ("malformed hello", b"{not json".decode(), None, 1008, "not valid JSON"),
            ("binary before hello", b"\x00\x01\x02\x03", None, 1008, "first message must be a JSON text"),
            ("rate too low", json.dumps({"sample_rate": 4000}), None, 1008, "outside 8000..192000"),
            ("rate too high", json.dumps({"sample_rate": 384000}), None, 1008, "outside 8000..192000"),
            ("unknown field", json.dumps({"sample_rate": 16000, "colour": 1}), None, 1008, "unknown field"),
            ("bad format", json.dumps({"sample_rate": 16000, "format": "mp3"}), None, 1008, "format must be"),
            ("text for audio", hello, "hello again", 1003, "expected binary audio"),
            ("odd s16le bytes", hello, b"\x00\x01\x02", 1007, "not a whole number of 2-byte frames"),
            ("audio after end", hello, [json.dumps({"end": True}), b"\x00\x00"], 1003, "after"),
            ("oversize message", hello, b"\x00" * 100000, 1009, "over 65536 bytes"),
        ]
        for name, first, then, want_code, want_text in cases:
            msgs, code, reason = asyncio.run(bad(s.url(), first, then))
            errs = [m["error"] for m in msgs if "error" in m]
            for m in msgs: validate(m)
            if name == "audio after end":  # the end may already have closed the stream: either is clean
                assert code in (1000, 1003), (name, code, msgs)
                continue
            assert code == want_code, "%s: close %s (%s), want %d" % (name, code, reason, want_code)
            assert errs and want_text in errs[0], "%s: error %s" % (name, errs)
            print("  bad input: %-20s -> close %d, %s" % (name, code, errs[0][:70]))
        assert s.http("/healthz")[0] == 200  # still serving
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, speed=4, block=1600))
        assert code == 1000 and len([m for m in msgs if "frame" in m]) == 179


def test_flood():
    with Server() as s:
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        big = payload * 8  # 24 s of audio sent as fast as the socket takes it
        msgs, code, _ = asyncio.run(stream(s.url(), big, r, ch, width, speed=0, block=8000))
        end = msgs[-1]["end"]
        assert code == 1000 and end["audio_blocks_dropped"] > 0, end
        assert s.metric("speechface_audio_blocks_dropped_total") >= end["audio_blocks_dropped"]
        print("  flood: 24 s of audio at once: %d frames, %d audio blocks dropped and counted" % (end["frames"], end["audio_blocks_dropped"]))


async def slow_and_fast(s, payload, r, ch, width):
    # A: a tiny receive buffer and no reading for 8 s; B: a normal client at the same time.
    sock = socket.socket(); sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096); sock.connect(("127.0.0.1", s.port))
    slow = await websockets.connect(s.url(), sock=sock, max_size=None, max_queue=1, read_limit=4096)
    await slow.send(json.dumps({"sample_rate": r, "format": "f32le", "channels": ch}))
    big = payload * 4

    async def feed_slow():
        t0 = time.monotonic(); step = 4800 * width
        for i in range(0, len(big), step):
            await slow.send(big[i:i + step])
            await asyncio.sleep(max(0.0, t0 + (i + step) / width / r / 2.0 - time.monotonic()))
        await slow.send(json.dumps({"end": True}))

    feeder = asyncio.create_task(feed_slow())
    fast = asyncio.create_task(stream(s.url(), payload, r, ch, width, speed=1.0))
    fast_msgs, fast_code, _ = await fast
    await asyncio.sleep(2.5)
    got = []
    try:
        async for m in slow: got.append(json.loads(m))
    except websockets.ConnectionClosed:
        pass
    await feeder
    return fast_msgs, fast_code, got


def test_slow_client():
    with Server("--send-queue-frames", "30") as s:
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        ref = live_frames(WAV16)
        fast_msgs, fast_code, got = asyncio.run(slow_and_fast(s, payload, r, ch, width))
        assert fast_code == 1000, fast_code
        same_frames([m for m in fast_msgs if "frame" in m], ref, "the other stream during a slow client")
        end = [m for m in got if "end" in m]
        assert end and end[0]["end"]["frames_dropped"] > 0, got[-1:]
        print("  slow client: %d frames dropped and counted; the other stream exact" % end[0]["end"]["frames_dropped"])
        assert s.metric("speechface_frames_dropped_total") >= end[0]["end"]["frames_dropped"]


async def disconnect(url, payload, r, ch, width):
    ws = await websockets.connect(url)
    await ws.send(json.dumps({"sample_rate": r, "format": "f32le", "channels": ch}))
    await ws.recv()
    await ws.send(payload[: len(payload) // 3])
    await asyncio.sleep(0.3)
    ws.transport.abort()  # no close handshake: the connection just goes


def test_disconnect_and_capacity():
    with Server("--max-streams", "2") as s:
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        asyncio.run(disconnect(s.url(), payload, r, ch, width))
        for _ in range(40):
            if s.metric("speechface_streams_open") == 0: break
            time.sleep(0.05)
        assert s.metric("speechface_streams_open") == 0, "the dropped stream is still open"

        async def capacity():
            a = await websockets.connect(s.url()); b = await websockets.connect(s.url())
            for w in (a, b):
                await w.send(json.dumps({"sample_rate": r})); await w.recv()
            try:
                await websockets.connect(s.url()); raise AssertionError("a third stream was accepted")
            except websockets.InvalidStatusCode as e:
                assert e.status_code == 503, e.status_code
            await a.close(); await b.close()
        asyncio.run(capacity())
        time.sleep(0.3)
        msgs, code, _ = asyncio.run(stream(s.url(), payload, r, ch, width, speed=4))
        assert code == 1000, "after the full server emptied, a stream is accepted again"
        print("  disconnect mid-stream: closed; --max-streams 2: third upgrade 503")


def test_cycles():
    with Server() as s:
        payload, r, ch, width = wav_payload(WAV16, "f32le")
        chunk = payload[: int(0.1 * r) * width]

        async def cycles(n):
            for _ in range(n):
                async with websockets.connect(s.url()) as ws:
                    await ws.send(json.dumps({"sample_rate": r}))
                    await ws.recv()
                    await ws.send(chunk)
        # Streams still closing when the next one opens overlap more on a loaded machine, and the
        # allocator keeps what they freed: RSS rose by up to 8.2 MB over 1000 cycles beside two CPU hogs
        # (and once in CI), with or without a warm-up, and not in proportion to the cycles. A leak
        # grows with them: 8 kB a cycle (16 MB over 2000) fails the check.
        asyncio.run(cycles(1000))
        time.sleep(0.5)
        before = s.rss_kb()
        t0 = time.time()
        asyncio.run(cycles(2000))
        time.sleep(1.0)
        after = s.rss_kb()
        assert s.metric("speechface_streams_open") == 0
        if not os.environ.get("SPEECHFACE_SANITIZED"):  # ASan's quarantine holds freed memory by design
            assert after - before < 16000, "RSS grew %d kB over 2000 cycles" % (after - before)
        print("  cycles: 2000 connect/disconnect in %.1f s, RSS %d -> %d kB" % (time.time() - t0, before, after))


def test_sigterm():
    with Server() as s:
        payload, r, ch, width = wav_payload(WAV16, "f32le")

        async def run():
            task = asyncio.create_task(stream(s.url(), payload * 3, r, ch, width, speed=1.0))
            await asyncio.sleep(2.0)
            s.p.send_signal(STOP)
            return await task
        msgs, code, reason = asyncio.run(run())
        assert code == 1001, (code, reason)
        assert "end" in msgs[-1] and msgs[-1]["end"]["frames"] > 100, msgs[-1]
        assert s.p.wait(timeout=10) == 0
        print("  %s: %d frames then end and close 1001 (%s); exit 0" % (STOP.name, msgs[-1]["end"]["frames"], reason))


TESTS = [test_frames, test_binary_frames, test_http, test_token_and_origin, test_origin_and_host, test_bad_input, test_flood, test_slow_client, test_disconnect_and_capacity,
         test_cycles, test_sigterm]

if __name__ == "__main__":
    only = os.environ.get("SF_ONLY")
    passed = failed = 0
    for t in TESTS:
        if only and only not in t.__name__: continue
        t0 = time.time()
        try:
            t(); passed += 1; print("PASS %s (%.1f s)" % (t.__name__, time.time() - t0))
        except Exception:
            failed += 1; print("FAIL %s" % t.__name__); traceback.print_exc()
        sys.stdout.flush()
    print("serve: %d passed, %d failed" % (passed, failed))
    sys.exit(1 if failed else 0)
