#!/usr/bin/python3
"""A non-browser client of `speechface serve` (WS /stream), for the tests and for users.

    stream_client.py URL WAV [--format f32le|s16le] [--controls arkit] [--block 4800] [--speed 1]
                     [--out FRAMES.jsonl] [--messages ALL.jsonl]

Sends the hello, the WAV's samples (16-bit PCM, any rate, mono or multi-channel as the file has it)
in binary messages paced at --speed x real time (0: as fast as possible; the server drops audio
arriving faster than 4x), then {"end": true}; writes every frame received (one JSON object per line) and
prints the hello and end messages to stderr. Exit 0 when the server closed with 1000.
"""
import argparse
import asyncio
import json
import struct
import sys
import time
import wave

import websockets


def read_wav(path):
    w = wave.open(path)
    assert w.getsampwidth() == 2, "16-bit PCM WAV expected"
    n, ch, rate = w.getnframes(), w.getnchannels(), w.getframerate()
    return w.readframes(n), n, ch, rate


async def run(args):
    pcm, n, ch, rate = read_wav(args.wav)
    if args.format == "f32le":
        ints = struct.unpack("<%dh" % (n * ch), pcm)
        payload = struct.pack("<%df" % (n * ch), *[v / 32768.0 for v in ints])
        width = 4
    else:
        payload, width = pcm, 2
    frames, messages = [], []
    async with websockets.connect(args.url, max_size=None) as ws:
        await ws.send(json.dumps({"sample_rate": rate, "format": args.format, "channels": ch, "controls": args.controls}))
        hello = json.loads(await ws.recv())
        messages.append(hello)
        print(json.dumps(hello), file=sys.stderr)

        async def sender():
            step = args.block * ch * width
            t0 = time.monotonic()
            for i in range(0, len(payload), step):
                await ws.send(payload[i:i + step])
                if args.speed > 0:
                    due = t0 + (i + step) / (ch * width) / rate / args.speed
                    await asyncio.sleep(max(0.0, due - time.monotonic()))
            await ws.send(json.dumps({"end": True}))

        send_task = asyncio.create_task(sender())
        try:
            async for m in ws:
                obj = json.loads(m)
                messages.append(obj)
                if "frame" in obj:
                    frames.append(m)
                elif "end" in obj or "error" in obj:
                    print(m, file=sys.stderr)
        except websockets.ConnectionClosed:
            pass
        await send_task
        code = ws.close_code
    if args.out:
        with open(args.out, "w") as f:
            f.write("".join(x + "\n" for x in frames))
    if args.messages:
        with open(args.messages, "w") as f:
            f.write("".join(json.dumps(x) + "\n" for x in messages))
    print("stream_client: %d frames, close code %s" % (len(frames), code), file=sys.stderr)
    return 0 if code == 1000 else 1


def main():
    p = argparse.ArgumentParser()
    p.add_argument("url")
    p.add_argument("wav")
    p.add_argument("--format", default="f32le", choices=["f32le", "s16le"])
    p.add_argument("--controls", default="arkit")
    p.add_argument("--block", type=int, default=4800)
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--out")
    p.add_argument("--messages")
    sys.exit(asyncio.run(run(p.parse_args())))


if __name__ == "__main__":
    main()
