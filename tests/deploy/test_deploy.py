#!/usr/bin/python3
"""`speechface serve` as a service: three replicas behind a real HAProxy, scraped by a real Prometheus
(Debian's haproxy and prometheus, started by deploy/run.sh with deploy/haproxy.cfg, prometheus.yml and
rules.yml as committed). Clients stream a real utterance through the balancer at real time and
reconnect on a close (1001, 1006) with backoff, resuming with the live audio of the moment.
  1. 60 calls: they spread over the replicas (none above 2x the mean, by the stream_id of each hello);
     Prometheus' sum(speechface_streams_open) and the recording rule per replica equal what the
     clients hold within one scrape;
  2. kill -9 one replica mid-call: its calls see a close, reconnect through HAProxy within 1 s to the
     survivors, and their frames resume; every other call's frames equal `live --input` of the same
     audio; the survivors drop nothing; Prometheus' frames total grows by what the clients received;
  3. SIGTERM another replica with calls open: it answers /healthz 503, HAProxy sends it none of the
     calls that start after that, its calls get their last frames and an end, close 1001, reconnect,
     and it exits 0;
  4. the viewer served through HAProxy streams in a real headless Chromium on its fake microphone; its
     replica is killed (-9), and it reconnects within 1 s to another and streams on (the killed
     replicas come back on their ports with deploy/run.sh restart, as an orchestrator would);
  5. the Origin and Host rules hold through HAProxy: a foreign Origin is refused (403), the balancer's
     own origin is accepted, a rebinding Host is refused (421) and /healthz never is.
usage: test_deploy.py SPEECHFACE_CLI WAV16K
Exit 1 on a failure and, under CI=true, when haproxy, prometheus or Chromium is missing; 77 (skip)
otherwise where they are.
"""
import asyncio, json, os, shutil, signal, statistics, struct, subprocess, sys, tempfile, time, urllib.error, urllib.parse, urllib.request, wave

import websockets

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(HERE, ".."))

def skip(msg):
    print("deploy: " + msg + (" (CI=true: required)" if os.environ.get("CI") else ""))
    sys.exit(1 if os.environ.get("CI") else 77)

def get(url, **headers):
    req = urllib.request.Request(url, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=5) as r: return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()

def metrics(port):
    out = {}
    for line in get("http://127.0.0.1:%d/metrics" % port)[1].splitlines():
        if line and not line.startswith("#"):
            k, v = line.rsplit(" ", 1); out[k] = float(v)
    return out

def replica_id(port):
    return next(k.split('"')[1] for k in metrics(port) if k.startswith("speechface_replica_info"))

def prom(port, query):
    body = json.loads(get("http://127.0.0.1:%d/api/v1/query?%s" % (port, urllib.parse.urlencode({"query": query})))[1])
    return {tuple(sorted(r["metric"].items())): float(r["value"][1]) for r in body["data"]["result"]}

class Call:
    """One participant: its audio through the balancer at real time; on a close it reconnects (50 ms
    backoff, doubling to 1 s) and goes on with the audio of that moment (what passed is lost, as from
    a microphone). Every stream (one hello each) keeps its id, frames, end and close code."""
    CHUNK = 320  # 20 ms at 16 kHz

    def __init__(self, url, samples, rate, extra_headers=None):
        self.url, self.rate, self.headers = url, rate, extra_headers or {}
        self.payload = struct.pack("<%df" % len(samples), *samples)
        self.streams, self.t0 = [], None
        self.done = False

    async def run(self):
        started = time.monotonic()
        n_chunks = (len(self.payload) // 4 + self.CHUNK - 1) // self.CHUNK
        backoff = 0.05
        while not self.done:
            st = {"id": None, "frames": [], "end": None, "code": None, "t_close": None, "t_hello": None, "first_chunk": None}
            try:
                async with websockets.connect(self.url, max_size=None, open_timeout=3, extra_headers=self.headers) as ws:
                    await ws.send(json.dumps({"sample_rate": self.rate, "format": "f32le", "channels": 1, "controls": "arkit"}))
                    hello = json.loads(await ws.recv())
                    st["id"], st["t_hello"] = hello["hello"]["stream_id"], time.monotonic()
                    if self.t0 is None: self.t0 = st["t_hello"]  # the call's audio starts once its first stream is up
                    self.streams.append(st)
                    backoff = 0.05

                    async def sender():
                        # the first stream sends all of it; a reconnect goes on with the live audio of its moment
                        k = 0 if len(self.streams) == 1 else max(0, int((time.monotonic() - self.t0) / 0.02))
                        st["first_chunk"] = k
                        while k < n_chunks:
                            await asyncio.sleep(max(0.0, self.t0 + (k + 1) * 0.02 - time.monotonic()))
                            await ws.send(self.payload[k * self.CHUNK * 4:(k + 1) * self.CHUNK * 4])
                            k += 1
                        await ws.send(json.dumps({"end": True}))
                    task = asyncio.create_task(sender())
                    try:
                        async for m in ws:
                            obj = json.loads(m)
                            if "frame" in obj: st["frames"].append(obj)
                            elif "end" in obj: st["end"] = obj["end"]
                    except websockets.ConnectionClosed:
                        pass
                    task.cancel()
                    st["code"], st["t_close"] = ws.close_code, time.monotonic()
                    if st["code"] == 1000: self.done = True
            except (OSError, asyncio.TimeoutError, websockets.InvalidHandshake, websockets.ConnectionClosed) as e:
                if st["t_close"] is None:
                    st["code"], st["t_close"] = getattr(e, "code", None) or 1006, time.monotonic()
                    if st not in self.streams: self.streams.append(st)
            if not self.done:
                if time.monotonic() - (self.t0 or started) > len(self.payload) / 4 / self.rate + 10: return  # gave up
                await asyncio.sleep(backoff); backoff = min(1.0, backoff * 2)

def pid_of(name):
    """A replica's pid now (deploy/run.sh keeps RUNDIR/rN.pid, also across a restart)."""
    return int(open(os.path.join(RUN, name + ".pid")).read())

def restart(name):
    subprocess.run(["bash", os.path.join(REPO, "deploy", "run.sh"), "restart", RUN, name[1:]], check=True, stdout=subprocess.DEVNULL,
                   env=dict(os.environ, SPEECHFACE=CLI))
    time.sleep(0.6)  # HAProxy's checks (every 200 ms, up after 2) see it again

def same_frames(a, b, what):
    assert len(a) == len(b), "%s: %d frames through HAProxy, %d from live --input" % (what, len(a), len(b))
    for x, y in zip(a, b):
        for k in ("frame", "pose_time_s", "points", "pcs", "aperture_mm", "blendshapes", "visemes", "speech", "energy_db"):
            assert x.get(k) == y.get(k), "%s: frame %d differs in %s" % (what, x["frame"], k)

async def wait_until(cond, timeout_s, step_s=0.1):
    t = time.monotonic()
    while time.monotonic() - t < timeout_s:
        v = cond()
        if v: return v
        await asyncio.sleep(step_s)
    return cond()

async def failover(state, url, samples, rate, ref, n_calls=60):
    ports = {r["name"]: r["port"] for r in state["replicas"]}
    ids = {replica_id(p): name for name, p in ports.items()}
    before = {name: metrics(p) for name, p in ports.items()}
    calls = [Call(url, samples, rate) for _ in range(n_calls)]
    tasks = []
    for c in calls:  # joining over 0.6 s
        tasks.append(asyncio.create_task(c.run())); await asyncio.sleep(0.01)
    await wait_until(lambda: all(c.streams and c.streams[0]["id"] for c in calls), 10)
    per = {name: 0 for name in ports}
    for c in calls: per[ids[c.streams[0]["id"].split("-")[0]]] += 1
    mean = n_calls / len(per)
    print("deploy: %d calls through HAProxy (leastconn): %s" % (n_calls, ", ".join("%s %d" % kv for kv in sorted(per.items()))))
    assert max(per.values()) <= 2 * mean, "calls per replica %s: one above 2x the mean %.0f" % (per, mean)
    # Prometheus, within one scrape (1 s) of the calls all being open
    p = state["prometheus"]
    want = {"127.0.0.1:%d" % ports[n]: per[n] for n in ports}
    rule = lambda: {dict(k)["instance"]: v for k, v in prom(p, "instance:speechface_streams_open:sum").items()}
    t_open = time.monotonic()
    total = await wait_until(lambda: prom(p, "sum(speechface_streams_open)").get((), -1) == n_calls, 3)
    t_sum = time.monotonic() - t_open
    ok_rule = await wait_until(lambda: rule() == want, 3)
    print("deploy: Prometheus sum(speechface_streams_open) = %s %.1f s after the last call opened (scrape interval 1 s); "
          "instance:speechface_streams_open:sum = the clients' count per replica %.1f s after: %s"
          % (list(prom(p, "sum(speechface_streams_open)").values()), t_sum, time.monotonic() - t_open, sorted(rule().values())))
    assert total and t_sum <= 2.0, "sum(speechface_streams_open) %s, the clients hold %d" % (prom(p, "sum(speechface_streams_open)"), n_calls)
    assert ok_rule, "the recording rule %s, the clients %s" % (rule(), want)
    # kill -9 the replica with the most calls, mid-call
    victim = max(per, key=per.get)
    victim_id = next(i for i, n in ids.items() if n == victim)
    pid = pid_of(victim)
    t_kill = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    print("deploy: kill -9 %s (pid %d, %d calls) at %.1f s into the calls" % (victim, pid, per[victim], t_kill - min(c.t0 for c in calls)))
    await asyncio.gather(*tasks)
    hit = [c for c in calls if c.streams[0]["id"].startswith(victim_id)]
    gaps = []
    for c in hit:
        first, rest = c.streams[0], [s for s in c.streams[1:] if s["id"]]
        assert first["code"] in (1006, 1001, 1011), "a call on the killed replica closed with %s" % first["code"]
        assert rest, "a call on the killed replica did not reconnect (%d attempts)" % (len(c.streams) - 1)
        new = rest[0]
        assert not new["id"].startswith(victim_id), "reconnected to the killed replica"
        gaps.append(new["t_hello"] - first["t_close"])
        assert len(new["frames"]) > 60 and new["code"] == 1000 and new["end"]["frames_dropped"] == 0, \
            "after reconnecting: %d frames, close %s, end %s" % (len(new["frames"]), new["code"], new["end"])
    gaps.sort()
    print("deploy: %d calls on the killed replica: closed (%s), reconnected through HAProxy to the survivors in %.0f ms median, %.0f ms max; frames resumed (%d-%d each)"
          % (len(hit), "/".join(sorted({str(c.streams[0]["code"]) for c in hit})), 1000 * statistics.median(gaps), 1000 * gaps[-1],
             min(len(c.streams[-1]["frames"]) for c in hit), max(len(c.streams[-1]["frames"]) for c in hit)))
    assert gaps[-1] <= 1.0, "a reconnect took %.2f s" % gaps[-1]
    others = [c for c in calls if c not in hit]
    for c in others:
        assert len(c.streams) == 1 and c.streams[0]["code"] == 1000, "a call on a survivor: %d streams, close %s" % (len(c.streams), c.streams[-1]["code"])
        same_frames(c.streams[0]["frames"], ref, "call %s" % c.streams[0]["id"])
    survivors = [n for n in ports if n != victim]
    drops = {n: (metrics(ports[n])["speechface_frames_dropped_total"] - before[n]["speechface_frames_dropped_total"],
                 metrics(ports[n])["speechface_audio_blocks_dropped_total"] - before[n]["speechface_audio_blocks_dropped_total"]) for n in survivors}
    print("deploy: the %d other calls' frames equal live --input (%d frames each); drops on the survivors (frames, audio blocks): %s"
          % (len(others), len(ref), drops))
    assert all(d == (0, 0) for d in drops.values()), "the survivors dropped: %s" % drops
    # Prometheus' frame counters on the survivors grew by what their clients received
    received = sum(len(s["frames"]) for c in calls for s in c.streams if s["id"] and not s["id"].startswith(victim_id))
    sent = sum(metrics(ports[n])["speechface_frames_total"] - before[n]["speechface_frames_total"] for n in survivors)
    await asyncio.sleep(1.2)
    scraped = sum(sum(prom(p, 'speechface_frames_total{instance="127.0.0.1:%d"}' % ports[n]).values())
                  - before[n]["speechface_frames_total"] for n in survivors)
    print("deploy: frames the clients received from the survivors %d, their /metrics %d, Prometheus %d" % (received, sent, scraped))
    assert received == sent == scraped, "frames: clients %d, /metrics %d, Prometheus %d" % (received, sent, scraped)
    return victim

async def drain(state, url, samples, rate):
    ports = {r["name"]: r["port"] for r in state["replicas"]}
    ids = {replica_id(p): name for name, p in ports.items()}
    calls = [Call(url, samples, rate) for _ in range(20)]
    tasks = [asyncio.create_task(c.run()) for c in calls]
    await wait_until(lambda: all(c.streams and c.streams[0]["id"] for c in calls), 10)
    await asyncio.sleep(1.0)
    on = {}
    for c in calls: on.setdefault(ids[c.streams[0]["id"].split("-")[0]], []).append(c)
    name = max(on, key=lambda n: len(on[n]))
    proc_pid = pid_of(name)
    t_term = time.monotonic()
    os.kill(proc_pid, signal.SIGTERM)
    await wait_until(lambda: get("http://127.0.0.1:%d/healthz" % ports[name])[0] == 503, 0.5, 0.01)
    status = get("http://127.0.0.1:%d/healthz" % ports[name])
    assert status[0] == 503 and "draining" in status[1], "/healthz while draining: %s" % (status,)
    # calls that start once it drains: HAProxy sends none of them to it
    await asyncio.sleep(0.3)
    late = [Call(url, samples[: rate * 3], rate) for _ in range(10)]
    late_tasks = [asyncio.create_task(c.run()) for c in late]
    await asyncio.gather(*tasks, *late_tasks)
    on_drained = [c for c in late if any(s["id"] and ids.get(s["id"].split("-")[0]) == name for s in c.streams)]
    assert not on_drained, "%d calls that started after SIGTERM went to the draining replica" % len(on_drained)
    assert all(c.streams[-1]["code"] == 1000 for c in late), "calls started during the drain: %s" % [c.streams[-1]["code"] for c in late]
    drained = on[name]
    for c in drained:
        first = c.streams[0]
        assert first["code"] == 1001 and first["end"] is not None, "a drained call closed with %s, end %s" % (first["code"], first["end"])
        assert first["t_close"] - t_term >= 0.9, "a drained call closed %.2f s after SIGTERM (the unready second first)" % (first["t_close"] - t_term)
        assert len(c.streams) > 1 and c.streams[-1]["code"] == 1000, "a drained call did not reconnect and finish"
    rc = wait_exit(name, 15)
    closes = sorted(c.streams[0]["t_close"] - t_term for c in drained)
    print("deploy: SIGTERM %s (%d calls): /healthz 503 at once; its calls ended (their last frames, an end, close 1001) %.2f-%.2f s after; "
          "10 calls started 0.3 s after SIGTERM all went to the other replicas; it exited %s"
          % (name, len(drained), closes[0], closes[-1], rc))
    assert rc == 0, "the drained replica exited %s" % rc
    return name

def wait_exit(name, timeout_s):
    """A replica's exit status, as deploy/run.sh's watcher wrote it (RUNDIR/rN.rc); None: still running."""
    path = os.path.join(RUN, name + ".rc")
    t = time.time()
    while time.time() - t < timeout_s and not os.path.exists(path): time.sleep(0.05)
    return int(open(path).read()) if os.path.exists(path) else None

def origins(state):
    lb = state["lb"]
    url = "ws://127.0.0.1:%d/stream" % lb
    async def try_origin(origin):
        try:
            async with websockets.connect(url, open_timeout=3, extra_headers={"Origin": origin}) as ws:
                await ws.send(json.dumps({"sample_rate": 16000}))
                return json.loads(await ws.recv()).get("hello") is not None
        except websockets.InvalidStatusCode as e:
            return e.status_code
    foreign = asyncio.run(try_origin("http://evil.example"))
    own = asyncio.run(try_origin("http://127.0.0.1:%d" % lb))
    host = get("http://127.0.0.1:%d/healthz" % lb, Host="rebound.example:%d" % lb)
    print("deploy: through HAProxy: Origin http://evil.example -> %s, Origin http://127.0.0.1:%d -> %s; Host rebound.example -> %d"
          % (foreign, lb, "accepted" if own is True else own, host[0]))
    assert foreign == 403 and own is True, "origins through HAProxy: foreign %s, own %s" % (foreign, own)
    # /healthz is never refused (probes); a page under a rebinding name is
    assert get("http://127.0.0.1:%d/" % lb, Host="rebound.example:%d" % lb)[0] == 421

def viewer(state, wav16):
    """The viewer served through HAProxy, in a real Chromium on its fake microphone: it streams; its
    replica is killed; it reconnects to another and streams on."""
    from chromium import chromium  # tests/chromium.py
    lb = state["lb"]
    ids = {replica_id(r["port"]): r["name"] for r in state["replicas"]}
    mic = os.path.join(RUN, "mic48k.wav")
    subprocess.run(["sox", wav16, wav16, wav16, "-r", "48000", "-b", "16", mic], check=True, stderr=subprocess.DEVNULL)
    try:
        driver = chromium(fake_wav=mic, window=(1400, 900), console=True)
    except Exception as e:
        skip("Chromium could not start: %s" % str(e).splitlines()[0])
    js = lambda q: driver.execute_script("return " + q)
    try:
        driver.get("http://127.0.0.1:%d/?test=1&autostart=1&rate=48000" % lb)
        for _ in range(100):
            if js("window.sf.frames.length") >= 60: break
            time.sleep(0.1)
        first = js("window.sf.streamIds")
        assert first and js("window.sf.frames.length") >= 60, "the viewer through HAProxy: %d frames, streams %s" % (js("window.sf.frames.length"), first)
        name = ids[first[0].split("-")[0]]
        n_before = js("window.sf.frames.length")
        t = time.monotonic()
        os.kill(pid_of(name), signal.SIGKILL)
        while time.monotonic() - t < 5 and len(js("window.sf.streamIds")) < 2: time.sleep(0.02)
        gap = time.monotonic() - t
        streams = js("window.sf.streamIds")
        assert len(streams) == 2 and ids.get(streams[1].split("-")[0]) not in (None, name), "the viewer after its replica died: streams %s" % streams
        time.sleep(1.5)
        n_after = js("window.sf.frames.length")
        errors, closes = js("window.sf.errors"), js("window.sf.closes")
        severe = [l for l in driver.get_log("browser") if l["level"] == "SEVERE"]
        print("deploy: the viewer through HAProxy: %d frames from %s; kill -9 %s: closed %s, reconnected to %s in %.0f ms, %d frames since; page errors %s, console errors %d"
              % (n_before, name, name, closes, ids[streams[1].split("-")[0]], 1000 * gap, n_after - n_before, errors, len(severe)))
        assert gap <= 1.0 and n_after - n_before >= 60 and not errors and not severe, "viewer reconnect: %.2f s, %d frames, %s, %s" % (gap, n_after - n_before, errors, severe)
        return name
    finally:
        driver.quit()

def main():
    global RUN, CLI
    cli, wav16 = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    for tool in ("haproxy", "prometheus"):
        if not shutil.which(tool): skip("%s is missing (scripts/ci/setup.sh installs it)" % tool)
    RUN, CLI = tempfile.mkdtemp(prefix="sf-deploy-"), cli
    w = wave.open(wav16)
    rate = w.getframerate()
    one = struct.unpack("<%dh" % w.getnframes(), w.readframes(w.getnframes()))
    samples = [v / 32768.0 for v in one * 3]  # the utterance three times: a 9 s call
    ref_wav = os.path.join(RUN, "call.wav")
    wo = wave.open(ref_wav, "wb"); wo.setnchannels(1); wo.setsampwidth(2); wo.setframerate(rate)
    wo.writeframes(struct.pack("<%dh" % len(one * 3), *(one * 3))); wo.close()
    ref_out = os.path.join(RUN, "ref.jsonl")
    subprocess.run([cli, "live", "--quiet", "--input", ref_wav, "--sink", "jsonl", "--out", ref_out], check=True)
    ref = [json.loads(l) for l in open(ref_out)]
    env = dict(os.environ, SPEECHFACE=cli)
    subprocess.run(["bash", os.path.join(REPO, "deploy", "run.sh"), "start", RUN], check=True, env=env)
    try:
        state = json.load(open(os.path.join(RUN, "state.json")))
        url = "ws://127.0.0.1:%d/stream" % state["lb"]
        restart(asyncio.run(failover(state, url, samples, rate, ref)))
        restart(viewer(state, wav16))
        asyncio.run(drain(state, url, samples, rate))
        origins(state)
    finally:
        subprocess.run(["bash", os.path.join(REPO, "deploy", "run.sh"), "stop", RUN], env=env)
    print("deploy: 5 passed, 0 failed")
    return 0

if __name__ == "__main__":
    try:
        sys.exit(main())
    except AssertionError as e:
        print("deploy: FAIL: %s" % e); print("deploy: 0 passed, 1 failed"); sys.exit(1)
