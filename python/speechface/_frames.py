"""Frames as numpy arrays: one `Frame` a pose, `Frames` a run of them, resampled to animation rates."""
from __future__ import annotations

from typing import List

import numpy as np

from . import _capi

FRAME_RATE_HZ = 60.0


class Frame:
    """One 60 Hz pose: what ``speechface_stream_pop`` wrote, copied out.

    Attributes: ``index``, ``pose_time_s``, ``capture_time_s``, ``emit_time_s`` (the steady clock's
    seconds), ``speech`` (bool), ``energy_db``, ``aperture_mm``, ``pcs`` and ``coords`` (arrays, mm;
    named by the model's ``coord_names``), ``controls`` (17 floats in [0, 1], or None when the
    stream was made without them).
    """

    __slots__ = ("index", "pose_time_s", "capture_time_s", "emit_time_s", "speech", "energy_db", "aperture_mm",
                 "pcs", "coords", "controls")

    @classmethod
    def from_struct(cls, f, model):
        r = cls()
        r.index, r.pose_time_s, r.capture_time_s, r.emit_time_s = f.index, f.pose_time_s, f.capture_time_s, f.emit_time_s
        r.speech, r.energy_db, r.aperture_mm = bool(f.speech), f.energy_db, f.aperture_mm
        r.pcs = np.array(f.pcs[:f.n_pcs])
        r.coords = np.array(f.points[:f.n_coords])
        r.controls = np.array(f.controls[:], dtype=np.float32) if f.has_controls else None
        return r

    def __repr__(self):
        return "speechface.Frame(index=%d, pose_time_s=%.4f, aperture_mm=%.3f)" % (self.index, self.pose_time_s, self.aperture_mm)


def _point_layout(coord_names):
    """Points and axes from "UL_x", "UL_y", ... when every point has the same axes, else None."""
    points, axes = [], {}
    for n in coord_names:
        p, _, a = n.rpartition("_")
        if p not in axes:
            points.append(p)
            axes[p] = []
        axes[p].append(a)
    first = axes[points[0]] if points else []
    if not points or any(axes[p] != first for p in points):
        return None
    return points, first


class Frames:
    """A run of frames as arrays, one row a frame.

    Attributes
    ----------
    index : (n,) int64
    pose_time : (n,) float64, seconds: the pose's stream time (delay-compensated)
    coords : (n, n_coords) float64, mm, columns named by ``coord_names`` ("UL_x", ...)
    points : (n, n_points, n_axes) float64, mm: ``coords`` by point (``point_names``, ``axes``), when
        every point has the same axes (else None)
    aperture_mm, energy_db : (n,) float64
    speech : (n,) bool
    pcs : (n, n_pcs) float64
    blendshapes : (n, 12) float32, ARKit's mouth shapes, named by ``blendshape_names``
    visemes : (n, 5) float32, the vowels aa ih ou ee oh; ``viseme_names(set)`` names them in VRM 1.0
        ("aa" ...) or VRM 0.x ("A" ...)
    fps : the frame rate (60, or what `at_fps` resampled to)
    """

    def __init__(self, index, pose_time, coords, aperture_mm, energy_db, speech, pcs, controls, coord_names, fps=FRAME_RATE_HZ):
        self.index = np.asarray(index, dtype=np.int64)
        self.pose_time = np.asarray(pose_time, dtype=np.float64)
        self.coords = np.asarray(coords, dtype=np.float64).reshape(len(self.index), len(coord_names))
        self.aperture_mm = np.asarray(aperture_mm, dtype=np.float64)
        self.energy_db = np.asarray(energy_db, dtype=np.float64)
        self.speech = np.asarray(speech, dtype=bool)
        self.pcs = np.asarray(pcs, dtype=np.float64)
        self.controls = None if controls is None else np.asarray(controls, dtype=np.float32).reshape(len(self.index), _capi.NUM_CONTROLS)
        self.coord_names = list(coord_names)
        self.fps = float(fps)
        self.duration_s = None  # the audio's length, when analyze made these frames
        layout = _point_layout(self.coord_names)
        if layout:
            self.point_names, self.axes = layout
            self.points = self.coords.reshape(len(self.index), len(self.point_names), len(self.axes))
        else:
            self.point_names, self.axes, self.points = [], [], None
        lib = _capi.lib
        self.blendshape_names = [lib.speechface_control_name(c, _capi.NAMES["arkit"]).decode() for c in range(_capi.N_BLENDSHAPES)]

    @classmethod
    def from_records(cls, records, model):
        n = len(records)
        k = len(records[0].pcs) if n else 0
        has_controls = bool(n) and records[0].controls is not None
        return cls([r.index for r in records], [r.pose_time_s for r in records],
                   np.array([r.coords for r in records]).reshape(n, len(model.coord_names)),
                   [r.aperture_mm for r in records], [r.energy_db for r in records], [r.speech for r in records],
                   np.array([r.pcs for r in records]).reshape(n, k),
                   np.array([r.controls for r in records]) if has_controls else None, model.coord_names)

    @classmethod
    def from_stream(cls, stream):
        return cls.from_records(list(stream), stream.model)

    def __len__(self) -> int:
        return len(self.index)

    @property
    def blendshapes(self):
        return None if self.controls is None else self.controls[:, :_capi.N_BLENDSHAPES]

    @property
    def visemes(self):
        return None if self.controls is None else self.controls[:, _capi.N_BLENDSHAPES:]

    def viseme_names(self, set: str = "vrm1") -> List[str]:
        if set not in ("vrm1", "vrm0"):
            raise ValueError("viseme name sets: vrm1, vrm0; got %r" % (set,))
        code = _capi.NAMES[set]
        return [_capi.lib.speechface_control_name(c, code).decode() for c in range(_capi.N_BLENDSHAPES, _capi.NUM_CONTROLS)]

    def control(self, name: str) -> np.ndarray:
        """One control's column by name (ARKit, VRM 1.0 or VRM 0.x)."""
        for s in _capi.NAMES.values():
            names = [_capi.lib.speechface_control_name(c, s).decode() for c in range(_capi.NUM_CONTROLS)]
            if name in names and self.controls is not None:
                return self.controls[:, names.index(name)]
        raise KeyError(name)

    def to_dict(self) -> dict:
        """Plain lists, one key a field (``json.dumps`` takes it)."""
        d = {"fps": self.fps, "index": self.index.tolist(), "pose_time": self.pose_time.tolist(),
             "aperture_mm": self.aperture_mm.tolist(), "energy_db": self.energy_db.tolist(), "speech": self.speech.tolist(),
             "coords": {n: self.coords[:, i].tolist() for i, n in enumerate(self.coord_names)}}
        if self.controls is not None:
            d["blendshapes"] = {n: self.blendshapes[:, i].tolist() for i, n in enumerate(self.blendshape_names)}
            d["visemes"] = {n: self.visemes[:, i].tolist() for i, n in enumerate(self.viseme_names())}
        return d

    def at_fps(self, fps: float) -> "Frames":
        """The frames resampled to an animation rate by averaging, not by taking the nearest.

        Frame k of the result is the pose at k / fps: the mean of the 60 Hz poses over
        [(k - 1/2) / fps, (k + 1/2) / fps), each 60 Hz pose holding over its own frame interval
        around its pose time, weighted by overlap (a box filter: a 24 fps key keeps a closure that
        falls between two keys, at its share). The speech flag is true where most of the interval
        is speech. Frames from 0 to the last pose's time.
        """
        fps = float(fps)
        if not fps > 0:
            raise ValueError("fps must be positive, got %r" % fps)
        n_in = len(self)
        if n_in == 0:
            return Frames([], [], np.zeros((0, len(self.coord_names))), [], [], [], np.zeros((0, self.pcs.shape[1])), None, self.coord_names, fps)
        t_end = self.pose_time[-1]
        n_out = int(np.floor(t_end * fps + 1e-9)) + 1
        in_edges = np.concatenate([[self.pose_time[0] - 0.5 / self.fps], self.pose_time + 0.5 / self.fps])
        lo = np.clip((np.arange(n_out) - 0.5) / fps, in_edges[0], in_edges[-1])
        hi = np.clip((np.arange(n_out) + 0.5) / fps, in_edges[0], in_edges[-1])

        def mean(x):  # x: (n_in, ...) held over in_edges; its interval means over [lo, hi)
            x2 = x.reshape(n_in, -1).astype(np.float64)
            c = np.vstack([np.zeros((1, x2.shape[1])), np.cumsum(x2 * np.diff(in_edges)[:, None], axis=0)])
            ci = np.stack([np.interp(hi, in_edges, c[:, j]) - np.interp(lo, in_edges, c[:, j]) for j in range(x2.shape[1])], axis=1)
            return (ci / (hi - lo)[:, None]).reshape((n_out,) + x.shape[1:])

        controls = None if self.controls is None else mean(self.controls).astype(np.float32)
        return Frames(np.arange(n_out), np.arange(n_out) / fps, mean(self.coords), mean(self.aperture_mm), mean(self.energy_db),
                      mean(self.speech.astype(np.float64)) > 0.5, mean(self.pcs), controls, self.coord_names, fps)

    def cues(self, fps: float = 24, duration_s: float = None) -> list:
        """Mouth cues in Rhubarb Lip Sync's shapes (A-F, X): a list of (start_s, end_s, shape), contiguous
        from 0 to the audio's end, each held at least one frame at `fps`; the rule and the hold of the
        `speechface cues` command (docs/CLI.md). Frames at 60 Hz only (not after `at_fps`).

        duration_s: the audio's length (default: `duration_s` as `analyze` set it, else the last pose's time).
        """
        from ._cues import mouth_cues, mouth_shape
        if self.fps != FRAME_RATE_HZ or self.controls is None:
            raise ValueError("cues need the 60 Hz frames with controls (not at_fps's, not controls=False)")
        d = duration_s if duration_s is not None else getattr(self, "duration_s", None)
        if d is None:
            d = float(self.pose_time[-1]) + 1 / FRAME_RATE_HZ if len(self) else 0.0
        shapes = [mouth_shape(self.controls[i], bool(self.speech[i])) for i in range(len(self))]
        return mouth_cues(shapes, FRAME_RATE_HZ, d, fps)

    def __repr__(self):
        return "speechface.Frames(%d frames at %g fps, %d coordinates)" % (len(self), self.fps, len(self.coord_names))
