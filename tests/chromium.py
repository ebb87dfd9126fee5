"""What the browser tests and benchmarks share: a free loopback port, a plain static web server
(python3 -m http.server) on it, and Debian's headless Chromium under Selenium (python3-selenium),
optionally with a fake microphone playing a WAV once. Pearson's r for the series they compare."""
import contextlib, os, socket, subprocess, sys, time

# SPEECHFACE_PIN_CPUS=0 (scripts/ci/slow-check.sh): the browser test, and so its Chromium, chromedriver,
# web server and speechface processes, which inherit it, on those CPUs only: a slower machine.
if os.environ.get("SPEECHFACE_PIN_CPUS"):
    os.sched_setaffinity(0, {int(c) for c in os.environ["SPEECHFACE_PIN_CPUS"].split(",")})

def free_port():
    s = socket.socket(); s.bind(("127.0.0.1", 0)); p = s.getsockname()[1]; s.close(); return p

def wait_for_port(port, tries=100):
    for _ in range(tries):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close(); return
        except OSError:
            time.sleep(0.05)

def pearson(a, b):
    n = len(a)
    if n < 3: return float("nan")
    ma = sum(a) / n; mb = sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    sa = sum((x - ma) ** 2 for x in a) ** 0.5; sb = sum((y - mb) ** 2 for y in b) ** 0.5
    return sab / (sa * sb) if sa > 0 and sb > 0 else float("nan")

@contextlib.contextmanager
def static_server(directory):
    """A static web server for directory on a free loopback port; yields the port."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1", "--directory", directory],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_port(port)
        yield port
    finally:
        proc.terminate(); proc.wait(timeout=10)

def chromium(fake_wav=None, window=None, console=False, extra_args=(), loop=False, gesture_needed=False, mic_allowed=True):
    """Headless Chromium (raises when it cannot start). fake_wav: the fake microphone plays it once
    (loop: over and over); window: (w, h); console: keep the page's console for
    driver.get_log("browser"); gesture_needed: audio starts only after a user gesture (a real
    browser's default: an AudioContext made without one is suspended); mic_allowed=False: the
    microphone permission is refused."""
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    opts = Options()
    args = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update",
            "--autoplay-policy=%s" % ("document-user-activation-required" if gesture_needed else "no-user-gesture-required"),
            "--enable-unsafe-swiftshader"]  # WebGL (the viewer's head) on the CPU
    if fake_wav:
        args += ["--use-fake-device-for-media-stream",
                 "--use-file-for-fake-audio-capture=%s%s" % (fake_wav, "" if loop else "%noloop")]
        args.append("--use-fake-ui-for-media-stream" if mic_allowed else "--deny-permission-prompts")
    if window:
        args.append("--window-size=%d,%d" % window)
    args += list(extra_args) + os.environ.get("SF_CHROMIUM_ARGS", "").split()
    for a in args:
        opts.add_argument(a)
    opts.binary_location = "/usr/bin/chromium"
    if console:
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)

def open_and_wait(driver, url, until, result="window.sf", seconds=30):
    """Loads url and polls the page's JS expression until (truthy) for up to seconds; returns the
    expression result (JSON-able)."""
    driver.get(url)
    for _ in range(int(seconds * 10)):
        if driver.execute_script("return !!(%s)" % until): break
        time.sleep(0.1)
    return driver.execute_script("return %s" % result)

class Cdp:
    """The DevTools protocol of a Selenium Chromium over its own WebSocket (python3-websockets), for
    what execute_cdp_cmd cannot reach: the page's AudioWorklet, a target of its own (type "worklet").
    call(method, params, target) with target "page" or "worklet"."""
    def __init__(self, driver, wait_s=10):
        import asyncio, json, urllib.request
        import websockets
        self.json, self.loop, self.n = json, asyncio.new_event_loop(), 0
        addr = driver.capabilities["goog:chromeOptions"]["debuggerAddress"]
        url = json.load(urllib.request.urlopen("http://%s/json/version" % addr))["webSocketDebuggerUrl"]
        async def connect():
            return await websockets.connect(url, max_size=None)
        self.ws = self.loop.run_until_complete(connect())
        self.sessions, self.events = {}, []
        page = [t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page"][0]
        self.sessions["page"] = self.call("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]
        self.call("Target.setAutoAttach", {"autoAttach": True, "waitForDebuggerOnStart": False, "flatten": True}, "page")
        deadline = time.time() + wait_s
        while "worklet" not in self.sessions and time.time() < deadline:
            self._read(0.5)

    def _read(self, timeout):
        import asyncio
        try:
            m = self.json.loads(self.loop.run_until_complete(asyncio.wait_for(self.ws.recv(), timeout)))
        except asyncio.TimeoutError:
            return None
        if m.get("method") == "Target.attachedToTarget" and m["params"]["targetInfo"]["type"] == "worklet":
            self.sessions["worklet"] = m["params"]["sessionId"]
        elif "method" in m:
            self.events.append(m)
        return m

    def call(self, method, params=None, target=None):
        self.n += 1
        msg = {"id": self.n, "method": method, "params": params or {}}
        if target: msg["sessionId"] = self.sessions[target]
        self.loop.run_until_complete(self.ws.send(self.json.dumps(msg)))
        while True:
            m = self._read(30)
            if m is None: raise RuntimeError("DevTools: no answer to " + method)
            if m.get("id") == self.n:
                if "error" in m: raise RuntimeError("DevTools %s: %s" % (method, m["error"]))
                return m["result"]

    def close(self):
        self.loop.run_until_complete(self.ws.close()); self.loop.close()

def rendered(driver, element_id, k, box=None):
    """The viewer with received frame k drawn (window.sf.render): element_id's pixels (PIL RGB),
    cropped to box {x, y, w, h} when given."""
    import io
    from PIL import Image
    driver.execute_script("window.sf.render(arguments[0])", k)
    time.sleep(0.15)
    img = Image.open(io.BytesIO(driver.find_element("id", element_id).screenshot_as_png)).convert("RGB")
    return img.crop((box["x"], box["y"], box["x"] + box["w"], box["y"] + box["h"])) if box else img

def pixel_share(a, b):
    """The share of pixels of two same-size images that differ by more than 60 in summed RGB."""
    return sum(1 for p, q in zip(a.getdata(), b.getdata()) if sum(abs(x - y) for x, y in zip(p, q)) > 60) / (a.size[0] * a.size[1])

def save_page(driver, k, png):
    """A screenshot of the whole page with received frame k drawn."""
    driver.execute_script("window.sf.render(arguments[0])", k)
    time.sleep(0.15)
    driver.save_screenshot(png)

def head_open_closed(driver):
    """The viewer's 3-D head at the most and the least open received frame (by jawOpen): (k_open,
    k_closed, their jawOpen, the share of the mouth box's pixels that differ)."""
    jaw = driver.execute_script("return window.sf.frames.map(f => f.blendshapes.jawOpen)")
    k_open, k_closed = max(range(len(jaw)), key=jaw.__getitem__), min(range(len(jaw)), key=jaw.__getitem__)
    box = driver.execute_script("return window.sf.head.mouthRect()")
    share = pixel_share(rendered(driver, "head", k_open, box), rendered(driver, "head", k_closed, box))
    return k_open, k_closed, (jaw[k_open], jaw[k_closed]), share
