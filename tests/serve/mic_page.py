#!/usr/bin/python3
"""The viewer as OBS' browser source would load it: ?source=mic&transparent=1 on `serve --mic`, in a real
headless Chromium with no microphone of its own. Checks that the page watched the server's microphone
(WS /frames?source=mic): its hello names the 12 blendshapes and the budget; the 3-D head drew the speech
frames (its jawOpen influence vs the received jawOpen r >= 0.99, jawOpen ranging over 0.2 or more); the
page is transparent (no header or panels, a transparent body, the head's clear alpha 0); no console
errors. usage: mic_page.py PORT. Exit 0, 1 (a failure, or no Chromium under CI=true) or 77 (no Chromium)."""
import os, sys, time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from chromium import chromium, pearson  # tests/chromium.py

def main(port):
    try:
        driver = chromium(window=(900, 700), console=True)
    except Exception as e:
        print("mic_page: Chromium could not start: %s" % str(e).splitlines()[0])
        return 1 if os.environ.get("CI") else 77
    try:
        driver.get("http://127.0.0.1:%d/?test=1&source=mic&autostart=1&transparent=1" % port)
        deadline, drawn = time.time() + 20, []
        while time.time() < deadline:
            log = driver.execute_script("return window.sf.head ? window.sf.head.log : []")
            drawn = [(j, v) for _, j, v in log if v is not None]
            if drawn and max(j for j, _ in drawn) > 0.3 and sum(1 for j, _ in drawn if j > 0.05) > 40: break
            time.sleep(0.2)
        hello = driver.execute_script("return window.sf.hello")
        assert hello and hello.get("source") == "mic" and len(hello.get("blendshapes", [])) == 12 and hello.get("latency_budget_ms", 0) > 0, \
            "the mic's hello: %s" % (hello and {k: hello[k] for k in hello if k != "points"})
        assert drawn, "the head drew no frame of the server's microphone"
        r = pearson([j for j, _ in drawn], [v for _, v in drawn])
        spread = max(j for j, _ in drawn) - min(j for j, _ in drawn)
        print("mic_page: %d frames drawn from the server's microphone, jawOpen range %.2f, head influence vs received r %.4f; budget %.1f ms"
              % (len(drawn), spread, r, hello["latency_budget_ms"]))
        assert spread > 0.2 and r >= 0.99, "head r %.4f, jawOpen range %.2f" % (r, spread)
        look = driver.execute_script("""return [getComputedStyle(document.body).backgroundColor,
            getComputedStyle(document.querySelector("header")).display, getComputedStyle(document.querySelector(".card.stats")).display,
            window.sf.head.renderer.getClearAlpha()]""")
        assert look == ["rgba(0, 0, 0, 0)", "none", "none", 0], "?transparent=1: body, header, panels, clear alpha = %s" % look
        severe = [l for l in driver.get_log("browser") if l["level"] == "SEVERE"]
        assert not severe, "console errors: %s" % severe
        print("mic_page: transparent page (body %s, header and panels hidden, clear alpha 0); no console errors" % look[0])
        return 0
    finally:
        driver.quit()

if __name__ == "__main__":
    try:
        sys.exit(main(int(sys.argv[1])))
    except AssertionError as e:
        print("mic_page: FAIL: %s" % e); sys.exit(1)
