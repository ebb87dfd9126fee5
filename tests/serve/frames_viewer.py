#!/usr/bin/python3
"""A viewer of `serve --mic` (WS /frames?source=mic): receives the hello and SECONDS of frames, writes
the frames (one JSON object per line) to OUT. usage: frames_viewer.py URL SECONDS OUT"""
import asyncio, json, sys, time
import websockets

async def main(url, seconds, out):
    async with websockets.connect(url) as ws:
        hello = json.loads(await ws.recv())
        assert hello["hello"]["source"] == "mic", hello
        frames, t0 = [], time.monotonic()
        while time.monotonic() - t0 < seconds:
            m = await asyncio.wait_for(ws.recv(), timeout=5)
            assert "frame" in json.loads(m), m[:200]
            frames.append(m)
    open(out, "w").write("".join(f + "\n" for f in frames))
    print("frames_viewer: %d frames" % len(frames))

asyncio.run(main(sys.argv[1], float(sys.argv[2]), sys.argv[3]))
