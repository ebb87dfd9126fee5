"""The Python package against the C API it wraps, on real recordings (run by tests/python/run.sh:
pytest in a venv where `pip install ./python` put the package, its library inside).

env: SPEECHFACE_DATA (the shared recordings), SPEECHFACE_CAPI_FRAMES (the Linux build's capi_frames:
the C API's frames at full precision, the reference).
"""
import ctypes
import os
import random
import subprocess
import threading
import time

import numpy as np
import pytest

import speechface

DATA = os.environ.get("SPEECHFACE_DATA", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data"))
CAPI_FRAMES = os.environ.get("SPEECHFACE_CAPI_FRAMES", "")
WAV = os.path.join(DATA, "stem-e2va", "audio", "CXYFNE11.wav")


def need(path, what):
    if not os.path.exists(path):
        if os.environ.get("CI"):
            pytest.fail("%s missing: %s (CI=true: required)" % (what, path))
        pytest.skip("%s missing: %s" % (what, path))


@pytest.fixture(scope="module")
def utterance():
    need(WAV, "the STEM-E2VA recordings")
    return speechface.read_audio(WAV)


def resampled(samples, rate, to):
    """sox's resampler (not ours), as the C API's other tests feed other rates."""
    r = subprocess.run(["sox", "-t", "f32", "-r", str(rate), "-c", "1", "-", "-t", "f32", "-r", str(to), "-"],
                       input=samples.astype("<f4").tobytes(), stdout=subprocess.PIPE, check=True)
    return np.frombuffer(r.stdout, "<f4").copy()


def c_api_frames(samples, rate):
    need(CAPI_FRAMES, "capi_frames (the Linux build)")
    out = subprocess.run([CAPI_FRAMES, str(rate)], input=samples.astype("<f4").tobytes(), stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, check=True).stdout.decode().split("\n")
    return [l.split() for l in out if l.strip()]


@pytest.mark.parametrize("rate", [16000, 48000])
def test_analyze_equals_the_c_api_to_the_float(utterance, rate):
    samples, r0 = utterance
    x = samples if rate == r0 else resampled(samples, r0, rate)
    ref = c_api_frames(x, rate)
    f = speechface.analyze(x, rate)
    assert len(f) == len(ref) > 100
    for i, row in enumerate(ref):  # index, aperture, points (%.17g: exact for a double), controls (%.9g: exact for a float)
        assert f.index[i] == int(row[0])
        assert f.aperture_mm[i] == float(row[1])
        assert np.array_equal(f.coords[i], np.array(row[2:2 + f.coords.shape[1]], dtype=np.float64))
        assert np.array_equal(f.controls[i], np.array(row[-17:], dtype=np.float32))
    assert f.points.shape == (len(ref), 7, 3) and f.point_names[:2] == ["UL", "LL"] and f.axes == ["x", "y", "z"]
    assert np.allclose(f.aperture_mm, f.points[:, 0, 2] - f.points[:, 1, 2])
    assert f.blendshape_names[0] == "jawOpen" and f.viseme_names("vrm1") == ["aa", "ih", "ou", "ee", "oh"]
    assert f.viseme_names("vrm0") == ["A", "I", "U", "E", "O"] and np.array_equal(f.control("jawOpen"), f.blendshapes[:, 0])
    assert f.speech.dtype == bool and f.speech.any() and not f.speech.all()
    assert np.array_equal(f.pose_time, f.index / 60.0)


def test_streaming_in_random_blocks_equals_analyze(utterance):
    samples, rate = utterance
    whole = speechface.analyze(samples, rate)
    rng = random.Random(7)
    got = []
    with speechface.Stream(rate=rate) as s:
        i = 0
        while i < len(samples):
            n = rng.choice([1, 7, 64, 160, 441, 512, 1000, 4096])
            s.push(samples[i:i + n])
            i += n
            got.extend(s)
        s.finish()
        got.extend(s)
        assert s.stats()["audio_blocks_dropped"] == 0
    f = speechface.Frames.from_records(got, speechface.Model.builtin())
    assert len(f) == len(whole)
    assert np.array_equal(f.coords, whole.coords) and np.array_equal(f.controls, whole.controls)


def test_int16_samples_are_scaled(utterance):
    samples, rate = utterance
    i16 = np.round(samples * 32768).clip(-32768, 32767).astype(np.int16)
    a = speechface.analyze(i16, rate)
    b = speechface.analyze(i16.astype(np.float32) / 32768, rate)
    assert np.array_equal(a.coords, b.coords)


def test_push_on_one_thread_pop_on_another(utterance):
    samples, rate = utterance
    whole = speechface.analyze(samples, rate)
    s = speechface.Stream(rate=rate, queue_blocks=4096)
    got, done = [], threading.Event()

    def pusher():
        for i in range(0, len(samples), 256):
            s.push(samples[i:i + 256])
        s.finish()
        done.set()

    t = threading.Thread(target=pusher)
    t.start()
    while True:
        f = s.pop()
        if f is not None:
            got.append(f)
        elif done.is_set():  # finished: what is left, then the end
            rest = list(s)
            got.extend(rest)
            if not rest:
                break
        else:
            time.sleep(0.0005)
    t.join()
    assert [g.index for g in got] == list(whole.index)
    assert np.array_equal(np.array([g.coords for g in got]), whole.coords)
    s.close()


def test_bad_input_raises_the_c_api_codes(tmp_path, utterance):
    samples, rate = utterance
    with pytest.raises(speechface.Error) as e:
        speechface.Stream(rate=100)
    assert e.value.code == speechface.Error.ARGUMENT and "100" in e.value.message
    bad = samples.copy()
    bad[1234] = np.nan
    with pytest.raises(speechface.Error) as e:
        speechface.analyze(bad, rate)
    assert e.value.code == speechface.Error.ARGUMENT and "index 1234" in e.value.message
    with pytest.raises(speechface.Error) as e:
        speechface.analyze(np.zeros(0, np.float32), rate)
    assert e.value.code == speechface.Error.ARGUMENT
    with pytest.raises(speechface.Error) as e:
        speechface.analyze(np.zeros((100, 2), np.float32), rate)
    assert e.value.code == speechface.Error.ARGUMENT and "mono" in e.value.message
    src = os.environ.get("SPEECHFACE_MODEL_FILE", "")
    need(src, "the built-in model file (SPEECHFACE_MODEL_FILE)")
    blob = open(src, "rb").read()
    cut = tmp_path / "truncated.sfm"
    cut.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(speechface.Error) as e:
        speechface.Model.load(cut)
    assert e.value.code == speechface.Error.MODEL_FILE and "truncated.sfm" in e.value.message
    with pytest.raises(speechface.Error) as e:
        speechface.Model.load(tmp_path / "none.sfm")
    assert e.value.code == speechface.Error.MODEL_FILE
    m = speechface.Model.from_bytes(blob, "bytes")
    assert speechface.Model.load(src).coord_names == m.coord_names
    s = speechface.Stream(m, rate)
    s.finish()
    with pytest.raises(speechface.Error) as e:
        s.push(samples[:100])
    assert e.value.code == speechface.Error.STATE
    s.close()
    with pytest.raises(speechface.Error) as e:
        s.pop()
    assert e.value.code == speechface.Error.STATE


def rss_kb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])


def test_ten_thousand_streams_made_and_freed_keep_rss_flat():
    m = speechface.Model.builtin()
    x = np.zeros(800, np.float32)
    for _ in range(1000):  # warm: the allocator's pools, the model's scratch
        with speechface.Stream(m, 16000) as s:
            s.push(x)
            list(s)
    before = rss_kb()
    for _ in range(10000):
        with speechface.Stream(m, 16000) as s:
            s.push(x)
            list(s)
    after = rss_kb()
    assert after - before < 4096, "RSS grew %d kB over 10 000 streams" % (after - before)


def test_at_fps_is_the_overlap_weighted_mean():
    # An independent reference: each output interval's overlap with each 60 Hz frame's interval,
    # computed pair by pair.
    n = 121
    rng = np.random.default_rng(3)
    ap = rng.normal(size=n)
    coords = rng.normal(size=(n, 3))
    f = speechface.Frames(np.arange(n), np.arange(n) / 60.0, coords, ap, ap * 0, ap > 0, np.zeros((n, 1)), None, ["P_x", "P_y", "P_z"])
    for fps in (24, 30, 60, 25):
        g = f.at_fps(fps)
        assert len(g) == int(np.floor(2.0 * fps + 1e-9)) + 1 and g.fps == fps
        for k in range(len(g)):
            lo, hi = max((k - 0.5) / fps, -0.5 / 60), min((k + 0.5) / fps, (n - 0.5) / 60)
            w = [max(0.0, min(hi, (j + 0.5) / 60) - max(lo, (j - 0.5) / 60)) for j in range(n)]
            assert abs(g.aperture_mm[k] - np.dot(w, ap) / sum(w)) < 1e-9, (fps, k)
        if fps == 60:
            assert np.allclose(g.aperture_mm, ap) and np.allclose(g.coords, coords)
        assert g.points.shape == (len(g), 1, 3)


def test_read_audio_formats(tmp_path, utterance):
    samples, rate = utterance
    for args, tol in ((["-b", "24"], 1e-4), (["-e", "floating-point", "-b", "32"], 1e-6), (["-b", "32"], 1e-4), (["-c", "2"], 1e-4)):
        out = tmp_path / ("x%d.wav" % len(args))
        subprocess.run(["sox", WAV] + args + [str(out)], check=True, stderr=subprocess.DEVNULL)
        x, r = speechface.read_audio(out)
        assert r == rate and len(x) == len(samples) and np.max(np.abs(x - samples)) <= tol, args
    (tmp_path / "bad.wav").write_bytes(b"RIFF\x00\x00\x00\x00WAVEjunk")
    with pytest.raises(speechface.Error) as e:
        speechface.read_audio(tmp_path / "bad.wav")
    assert "no fmt chunk" in e.value.message


def test_latency_budget_and_low_latency_preset():
    a = speechface.Stream(rate=48000)
    b = speechface.Stream(speechface.Model.builtin(low_latency=True), 48000)
    c = speechface.Stream(rate=48000, low_latency=True)
    assert a.latency_budget_ms - b.latency_budget_ms == pytest.approx(1000 / 60 + 5, abs=1.5)
    assert b.latency_budget_ms == pytest.approx(c.latency_budget_ms, abs=0.05)  # the compute part is measured
    assert speechface.version() == "0.6.0"
    assert ctypes.sizeof(speechface._capi.Frame) > 1000


CLI = os.environ.get("SPEECHFACE_CLI", "")


def test_cues_equal_the_cli_and_every_format_parses(tmp_path):
    """Frames.cues equals `speechface cues` (the same rule and hold over the same C API frames), and
    each of its files reads back by a strict reader of the format Rhubarb documents."""
    import json
    import re
    import xml.etree.ElementTree as ET
    need(CLI, "the speechface CLI (SPEECHFACE_CLI)")
    wav = os.path.join(DATA, "fixtures", "hprc", "audio", "F01_B01_S01_R01_N.wav")
    need(wav, "the English fixtures")
    samples, rate = speechface.read_audio(wav)
    frames = speechface.analyze(samples, rate)
    out = {}
    for fmt in ("tsv", "json", "xml", "dat"):
        p = tmp_path / ("cues." + fmt)
        subprocess.run([CLI, "cues", "--audio", wav, "--format", fmt, "--fps", "24", "--out", str(p)], check=True, stderr=subprocess.DEVNULL)
        out[fmt] = p.read_text()
    duration = float(out["tsv"].splitlines()[-1].split("\t")[0])
    assert abs(duration - len(samples) / rate) <= 0.005 + 1e-9
    # TSV: "start<TAB>shape" lines, then the end with X
    rows = out["tsv"].splitlines()
    assert all(re.fullmatch(r"\d+\.\d\d\t[ABCDEFGHX]", r) for r in rows), rows
    tsv = [(float(r.split("\t")[0]), r.split("\t")[1]) for r in rows]
    assert tsv[-1] == (duration, "X")
    cues = [(tsv[i][0], tsv[i + 1][0], tsv[i][1]) for i in range(len(tsv) - 1)]
    for fps in (24,):
        mine = frames.cues(fps)
        assert mine == cues, (mine[:5], cues[:5])
    # contiguous, monotone, covering the audio, each at least a 24 fps frame (less the 10 ms grid)
    assert cues[0][0] == 0.0 and cues[-1][1] == duration
    assert all(a[1] == b[0] and a[2] != b[2] for a, b in zip(cues, cues[1:]))
    assert all(e - s >= 1 / 24 - 0.01 - 1e-9 for s, e, _ in cues)
    assert {c[2] for c in cues} <= set("ABCDEFX") and len({c[2] for c in cues}) >= 3
    # JSON: metadata {soundFile, duration}, mouthCues [{start, end, value}]
    j = json.loads(out["json"])
    assert set(j) == {"metadata", "mouthCues"} and set(j["metadata"]) == {"soundFile", "duration"}
    assert j["metadata"]["soundFile"] == os.path.abspath(wav) and j["metadata"]["duration"] == duration
    assert all(set(c) == {"start", "end", "value"} for c in j["mouthCues"])
    assert [(c["start"], c["end"], c["value"]) for c in j["mouthCues"]] == cues
    # XML: rhubarbResult > metadata(soundFile, duration), mouthCues > mouthCue[start, end] shape
    root = ET.fromstring(out["xml"])
    assert root.tag == "rhubarbResult" and [e.tag for e in root] == ["metadata", "mouthCues"]
    assert [e.tag for e in root[0]] == ["soundFile", "duration"] and float(root[0][1].text) == duration
    assert all(e.tag == "mouthCue" and set(e.attrib) == {"start", "end"} for e in root[1])
    assert [(float(e.get("start")), float(e.get("end")), e.text) for e in root[1]] == cues
    # .dat: MohoSwitch1, then "frame shape" with frames from 1, increasing; the end with X
    lines = out["dat"].splitlines()
    assert lines[0] == "MohoSwitch1" and all(re.fullmatch(r"\d+ [ABCDEFGHX]", l) for l in lines[1:])
    dat = [(int(l.split()[0]), l.split()[1]) for l in lines[1:]]
    assert dat[0][0] == 1 and all(a[0] < b[0] for a, b in zip(dat, dat[1:])) and dat[-1][1] == "X"
    assert dat[:-1] == [(1 + int(24 * s), v) for s, _, v in cues][:len(dat) - 1]
