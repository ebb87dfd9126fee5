"""Audio files without a dependency: WAV through the standard library (PCM 8/16/24/32-bit, float
32/64, WAVE_FORMAT_EXTENSIBLE), any format python3-soundfile reads when it is installed."""
import os
import struct
from typing import Tuple, Union

import numpy as np


def read_audio(path: Union[str, "os.PathLike[str]"]) -> Tuple[np.ndarray, int]:
    """Reads an audio file, mixed to mono.

    Returns
    -------
    samples : (n,) float32 in [-1, 1]
    rate : int, Hz
    """
    try:
        import soundfile  # optional: FLAC, Ogg, ... (python3-soundfile)
    except ImportError:
        soundfile = None
    if soundfile is not None and not str(path).lower().endswith(".wav"):
        data, rate = soundfile.read(str(path), dtype="float32", always_2d=True)
        return data.mean(axis=1).astype(np.float32), int(rate)
    return _read_wav(path)


def _read_wav(path):
    from . import Error  # the package's error type
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 12 or data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise Error(Error.ARGUMENT, "%s: not a WAV file (no RIFF/WAVE header)" % path)
    pos, fmt, pcm = 12, None, None
    while pos + 8 <= len(data):
        cid, size = data[pos:pos + 4], struct.unpack("<I", data[pos + 4:pos + 8])[0]
        body = data[pos + 8:pos + 8 + size]
        if cid == b"fmt ":
            if len(body) < 16:
                raise Error(Error.ARGUMENT, "%s: fmt chunk of %d bytes" % (path, len(body)))
            tag, channels, rate, _, block, bits = struct.unpack("<HHIIHH", body[:16])
            if tag == 0xFFFE and len(body) >= 26:
                tag = struct.unpack("<H", body[24:26])[0]  # the subformat GUID's first two bytes
            fmt = (tag, channels, rate, block, bits)
        elif cid == b"data":
            pcm = body
        pos += 8 + size + (size & 1)
    if fmt is None or pcm is None:
        raise Error(Error.ARGUMENT, "%s: no %s chunk" % (path, "fmt" if fmt is None else "data"))
    tag, channels, rate, block, bits = fmt
    if channels < 1 or block < 1:
        raise Error(Error.ARGUMENT, "%s: %d channels, block %d" % (path, channels, block))
    n = len(pcm) // block
    raw = pcm[:n * block]
    if tag == 1 and bits == 8:
        x = (np.frombuffer(raw, np.uint8).astype(np.float32) - 128) / 128
    elif tag == 1 and bits == 16:
        x = np.frombuffer(raw, "<i2").astype(np.float32) / 32768
    elif tag == 1 and bits == 24:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        x = (np.where(v >= 1 << 23, v - (1 << 24), v) / float(1 << 23)).astype(np.float32)
    elif tag == 1 and bits == 32:
        x = (np.frombuffer(raw, "<i4") / 2147483648.0).astype(np.float32)
    elif tag == 3 and bits in (32, 64):
        x = np.frombuffer(raw, "<f4" if bits == 32 else "<f8").astype(np.float32)
    else:
        raise Error(Error.ARGUMENT, "%s: WAV format %d with %d bits is not read here (install python3-soundfile)" % (path, tag, bits))
    return x.reshape(n, channels).mean(axis=1).astype(np.float32), int(rate)
