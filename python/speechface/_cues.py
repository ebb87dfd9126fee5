"""Mouth cues in Rhubarb Lip Sync's shapes, as models/cues.cpp makes them (the `speechface cues`
command): the same rule, the same hold, the same 10 ms grid. tests/python checks the two agree."""
from typing import List, Tuple

import numpy as np

# control indices (include/speechface/speechface.h)
JAW, CLOSE, FUNNEL, PUCKER, OU, OH = 0, 1, 2, 3, 14, 16


def mouth_shape(c, speech: bool) -> str:
    """One frame's shape: X rest, A closed, B slightly open, C open, D wide open, E slightly rounded,
    F puckered (docs/CLI.md "cues")."""
    if not speech:
        return "X"
    f = np.float32
    jaw = f(c[JAW])
    if jaw < f(0.15) or f(c[CLOSE]) >= f(0.5):
        return "A"
    if max(f(c[PUCKER]), f(c[OU])) >= f(0.35) and jaw < f(0.35):
        return "F"
    if max(f(c[FUNNEL]), f(c[OH])) >= f(0.3):
        return "E"
    if jaw < f(0.35):
        return "B"
    if jaw < f(0.55):
        return "C"
    return "D"


def mouth_cues(shapes: List[str], frame_rate_hz: float, duration_s: float, hold_fps: float) -> List[Tuple[float, float, str]]:
    """Per-frame shapes -> contiguous (start, end, shape) cues from 0 to duration_s, each at least one
    frame of hold_fps (a shorter run joins the cue before it), times on a 10 ms grid."""
    if not (0 < hold_fps <= 100):
        raise ValueError("fps must be in (0, 100] (cues are on a 10 ms grid)")
    if not (duration_s > 0):
        raise ValueError("the audio has no duration")
    runs = []
    for n, s in enumerate(shapes):
        t = min(duration_s, n / frame_rate_hz)
        if t >= duration_s:
            break
        if not runs or runs[-1][2] != s:
            runs.append([t, t, s])
    if not runs:
        runs = [[0.0, 0.0, "X"]]
    runs[0][0] = 0.0
    for i in range(len(runs) - 1):
        runs[i][1] = runs[i + 1][0]
    runs[-1][1] = duration_s
    min_s = 1.0 / hold_fps
    changed = True
    while changed and len(runs) > 1:
        changed = False
        for i in range(len(runs)):
            if len(runs) <= 1:
                break
            if runs[i][1] - runs[i][0] >= min_s - 1e-9:
                continue
            if i == 0:
                runs[1][0] = runs[0][0]
            else:
                runs[i - 1][1] = runs[i][1]
            del runs[i]
            changed = True
            break
        i = 0
        while i + 1 < len(runs):
            if runs[i][2] == runs[i + 1][2]:
                runs[i][1] = runs[i + 1][1]
                del runs[i + 1]
            else:
                i += 1
    for r in runs:
        r[0] = round_half_away(r[0] * 100.0) / 100.0
    for i in range(len(runs) - 1):
        runs[i][1] = runs[i + 1][0]
    runs[-1][1] = round_half_away(duration_s * 100.0) / 100.0
    return [(a, b, s) for a, b, s in runs]


def round_half_away(x: float) -> float:
    """C's round(): halves away from zero (Python's round() goes to even)."""
    return float(np.sign(x) * np.floor(abs(x) + 0.5))
