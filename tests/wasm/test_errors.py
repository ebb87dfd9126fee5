#!/usr/bin/python3
"""The JS package's error paths in a real Chromium (headless), as a page meets them: Chromium starts
audio only after a user gesture (a real browser's default) and refuses the microphone
(--deny-permission-prompts); tests/wasm/errors.html tries each. Every case must reject with a
SpeechfaceError of its code whose message names the cause and says what to do:
  - a model URL that answers 404: code 1 (Argument), "HTTP 404" and "check the URL";
  - a file that is not a model: code 2 (ModelFile), "not a model file" and ".sfm";
  - an AudioContext made without a user gesture (suspended): createNode, code 4 (State), "user gesture"
    and "resume()";
  - the microphone refused: microphone(), code 4 (State), "permission refused" and "allow".
No other page error.
usage: test_errors.py REPO
Exit 77 (skip) where Chromium or the wasm build is missing and CI is not set."""
import os, sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from chromium import chromium, open_and_wait, static_server  # tests/chromium.py

WANT = {
    "model404": (1, ["HTTP 404", "check the URL"]),
    "notAModel": (2, ["not a model file", ".sfm"]),
    "suspended": (4, ["suspended", "user gesture", "resume()"]),
    "micRefused": (4, ["permission refused", "allow"]),
}

def main():
    repo = os.path.abspath(sys.argv[1])
    if not os.path.exists(os.path.join(repo, "js", "dist", "speechface.wasm")):
        print("test_errors: js/dist/speechface.wasm missing", file=sys.stderr); sys.exit(1 if os.environ.get("CI") else 77)
    wav = os.path.realpath(os.path.join(repo, "..", "shared", "data", "stem-e2va", "audio", "CXYFNE11.wav"))
    with static_server(repo) as port:
        try:
            d = chromium(fake_wav=wav, gesture_needed=True, mic_allowed=False)
        except Exception as e:
            print("test_errors: no Chromium: %s" % e, file=sys.stderr); sys.exit(1 if os.environ.get("CI") else 77)
        try:
            sf = open_and_wait(d, "http://127.0.0.1:%d/tests/wasm/errors.html" % port, "window.sf && window.sf.done")
        finally:
            d.quit()
    failures = []
    if not sf or not sf.get("done"): failures.append("the page did not finish: %s" % sf)
    else:
        if sf["contextState"] != "suspended": failures.append("the AudioContext was %s without a gesture" % sf["contextState"])
        for name, (code, words) in WANT.items():
            c = sf["cases"].get(name, {})
            print("%-10s -> %s" % (name, c))
            if not c.get("error"): failures.append("%s: no error" % name); continue
            if not c.get("speechface"): failures.append("%s: not a SpeechfaceError: %s" % (name, c)); continue
            if c["code"] != code: failures.append("%s: code %s, wanted %d" % (name, c["code"], code))
            for w in words:
                if w not in c["message"]: failures.append("%s: %r does not say %r" % (name, c["message"], w))
        if sf["errors"]: failures.append("page errors: %s" % sf["errors"])
    for f in failures: print("FAIL: " + f, file=sys.stderr)
    sys.exit(1 if failures else 0)

if __name__ == "__main__":
    main()
