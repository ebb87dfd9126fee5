"""speechface: speech in, 60 Hz face frames out, from Python.

A thin layer over the engine's C API (``include/speechface/speechface.h``) through ctypes: no compiled
extension, so the same module runs in any CPython 3.8+ and inside Blender's own Python. Frames come
back as numpy arrays.

>>> import speechface
>>> samples, rate = speechface.read_audio("speech.wav")
>>> frames = speechface.analyze(samples, rate)            # the built-in model
>>> frames.blendshapes[:, frames.blendshape_names.index("jawOpen")]
>>> frames.at_fps(24).aperture_mm                          # for a 24 fps animation

Units: seconds, Hz, millimetres (points, aperture), dBFS (energy); controls in [0, 1].
"""
from __future__ import annotations

import ctypes
import os
import threading
from typing import Iterator, List, Optional, Union

import numpy as np

from . import _capi
from ._audio import read_audio
from ._frames import Frame, Frames

__all__ = ["Error", "Model", "Stream", "Frame", "Frames", "analyze", "read_audio", "version"]

ERROR_NAMES = {0: "OK", 1: "ARGUMENT", 2: "MODEL_FILE", 3: "NO_MEMORY", 4: "STATE", 5: "INTERNAL"}


class Error(Exception):
    """A failure the C API reported, or a bad argument caught before it.

    Attributes
    ----------
    code : int
        The C API's ``speechface_error`` (1 argument, 2 model file, 3 memory, 4 state, 5 internal).
    name : str
        Its name: ``"ARGUMENT"``, ``"MODEL_FILE"``, ...
    """

    ARGUMENT, MODEL_FILE, NO_MEMORY, STATE, INTERNAL = 1, 2, 3, 4, 5

    def __init__(self, code: int, message: str):
        super().__init__("%s (%s)" % (message, ERROR_NAMES.get(code, code)))
        self.code = code
        self.name = ERROR_NAMES.get(code, str(code))
        self.message = message


def _raise_last(what):
    code = _capi.lib.speechface_last_error_code() or Error.INTERNAL
    message = (_capi.lib.speechface_last_error() or b"").decode("utf-8", "replace") or what
    raise Error(code, message)


def version() -> str:
    """The library's version, e.g. ``"0.6.0"``."""
    return _capi.lib.speechface_version().decode()


class Model:
    """A trained model: the built-in one, a ``.sfm`` file from ``speechface train``, or its bytes.

    Models are immutable and may be shared by any number of streams and threads.
    """

    def __init__(self, handle, name, low_latency=False):
        if not handle:
            _raise_last("cannot make the model")
        self._h = handle
        self.name = name
        self.low_latency = bool(low_latency)  # the streams' default for the preset
        lib = _capi.lib
        self.coord_names = [lib.speechface_model_coord_name(handle, i).decode() for i in range(lib.speechface_model_n_coords(handle))]

    @classmethod
    def builtin(cls, low_latency: bool = False) -> "Model":
        """The model embedded in the library (trained on STEM-E2VA's three speakers).

        Parameters
        ----------
        low_latency : bool
            Streams made from it default to the low-latency preset: the held triangle (one frame
            sooner) and the built-in's twin analysed with a 20 ms window (5 ms sooner).
        """
        return cls(_capi.lib.speechface_model_builtin(), "built-in", low_latency)

    @classmethod
    def load(cls, path: Union[str, "os.PathLike[str]"], low_latency: bool = False) -> "Model":
        """A model file. Raises `Error` (``MODEL_FILE``) for a missing, truncated or corrupt file."""
        return cls(_capi.lib.speechface_model_load(str(path).encode("utf-8")), str(path), low_latency)

    @classmethod
    def from_bytes(cls, data: bytes, name: str = "model bytes", low_latency: bool = False) -> "Model":
        """A model file's bytes, validated as a file is."""
        data = bytes(data)
        return cls(_capi.lib.speechface_model_load_memory(data, len(data), name.encode("utf-8")), name, low_latency)

    def control_names(self, set: str = "arkit") -> List[str]:
        """The 17 controls' names in a name set: ``"arkit"`` (blendshapes), ``"vrm1"`` or ``"vrm0"``
        (visemes); ``""`` where the set has no name for a control."""
        code = _name_set(set)
        return [_capi.lib.speechface_control_name(c, code).decode() for c in range(_capi.NUM_CONTROLS)]

    def supports(self, control: Union[str, int]) -> bool:
        """Whether the model's points support a control (by ARKit or viseme name, or index)."""
        if isinstance(control, str):
            for s in _capi.NAMES.values():
                names = [_capi.lib.speechface_control_name(c, s).decode() for c in range(_capi.NUM_CONTROLS)]
                if control in names:
                    control = names.index(control)
                    break
            else:
                raise Error(Error.ARGUMENT, "no control named %r" % control)
        return bool(_capi.lib.speechface_model_supports_control(self._h, int(control)))

    def __del__(self):
        h, self._h = getattr(self, "_h", None), None
        if h and _capi is not None and _capi.lib is not None:
            _capi.lib.speechface_model_free(h)

    def __repr__(self):
        return "speechface.Model(%r, %d coordinates)" % (self.name, len(self.coord_names))


def _name_set(s):
    if s not in _capi.NAMES:
        raise Error(Error.ARGUMENT, "name set must be arkit, vrm1 or vrm0, got %r" % (s,))
    return _capi.NAMES[s]


_builtin_lock = threading.Lock()
_builtin = {}


def _default_model(low_latency=False):
    with _builtin_lock:
        if low_latency not in _builtin:
            _builtin[low_latency] = Model.builtin(low_latency)
        return _builtin[low_latency]


def _as_samples(samples):
    """Mono float32 from a float or int16 array (int16 scaled by 1/32768); NaN or Inf refused."""
    a = np.asarray(samples)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim != 1:
        raise Error(Error.ARGUMENT, "samples must be mono, a 1-D array; got shape %s" % (a.shape,))
    if a.dtype == np.int16:
        a = a.astype(np.float32) / np.float32(32768.0)
    elif a.dtype.kind == "f":
        a = a.astype(np.float32, copy=False)
    else:
        raise Error(Error.ARGUMENT, "samples must be float or int16, got %s" % a.dtype)
    bad = ~np.isfinite(a)
    if bad.any():
        raise Error(Error.ARGUMENT, "samples are not finite (NaN or Inf) at index %d" % int(np.argmax(bad)))
    return np.ascontiguousarray(a)


class Stream:
    """A live stream: push audio as it comes, take the frames that are ready.

    One thread may push while another takes frames (the analysis runs in the taker's calls). A
    stream keeps its model alive.

    Parameters
    ----------
    model : Model, optional
        Default: the built-in model (with ``low_latency``, its 20 ms twin).
    rate : float
        The rate of the pushed samples, 8000 to 192000 Hz; resampled inside.
    max_candidates, smoother_ms, speech_threshold_db, queue_blocks : optional
        The C API's options (``speechface_options``); None keeps its default.
    controls : bool
        Compute the avatar controls (blendshapes and visemes).
    low_latency : bool, optional
        The low-latency preset; default: the model's ``low_latency``.
    """

    def __init__(self, model: Optional[Model] = None, rate: float = 16000, *, max_candidates: Optional[int] = None,
                 smoother_ms: Optional[float] = None, controls: bool = True, speech_threshold_db: Optional[float] = None,
                 queue_blocks: Optional[int] = None, low_latency: Optional[bool] = None):
        if model is None:
            model = _default_model(bool(low_latency))
        self.model = model
        self.rate = float(rate)
        o = _capi.Options()
        o.struct_size = ctypes.sizeof(o)
        _capi.lib.speechface_options_default(ctypes.byref(o))
        if max_candidates is not None:
            o.max_candidates = int(max_candidates)
        if smoother_ms is not None:
            o.smoother_ms = float(smoother_ms)
        if speech_threshold_db is not None:
            o.speech_threshold_db = float(speech_threshold_db)
        if queue_blocks is not None:
            o.queue_blocks = int(queue_blocks)
        o.controls = 1 if controls else 0
        o.low_latency = 1 if (model.low_latency if low_latency is None else low_latency) else 0
        self._h = _capi.lib.speechface_stream_create(model._h, self.rate, ctypes.byref(o))
        if not self._h:
            _raise_last("cannot make the stream")
        self._frame = _capi.Frame()
        self._frame.struct_size = ctypes.sizeof(self._frame)

    def push(self, samples: "np.typing.ArrayLike") -> bool:
        """Pushes mono samples (float or int16, any length). Returns True if some were dropped
        because the input queue was full (counted in `stats`); take frames while pushing."""
        a = _as_samples(samples)
        r = _capi.lib.speechface_stream_push(self._handle(), a.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), a.size)
        if r < 0:
            _raise_last("push failed")
        return r == 1

    def finish(self) -> None:
        """End of input: the rest is analysed and the smoother flushed; take the last frames after."""
        if _capi.lib.speechface_stream_finish(self._handle()) < 0:
            _raise_last("finish failed")

    def pop(self) -> Optional[Frame]:
        """The next ready `Frame`, or None."""
        r = _capi.lib.speechface_stream_pop(self._handle(), ctypes.byref(self._frame))
        if r < 0:
            _raise_last("pop failed")
        return Frame.from_struct(self._frame, self.model) if r == 1 else None

    def __iter__(self) -> Iterator[Frame]:
        """The frames ready now (stops when none is; push more and iterate again)."""
        while True:
            f = self.pop()
            if f is None:
                return
            yield f

    def frames(self) -> Frames:
        """All frames ready now, as one `Frames`."""
        return Frames.from_stream(self)

    @property
    def latency_budget_ms(self) -> float:
        """Audio to poppable frame, excluding the caller's device buffer."""
        return _capi.lib.speechface_stream_latency_budget_ms(self._handle())

    def stats(self) -> dict:
        """frames_out, audio_blocks_dropped, samples_analysed, compute and latency figures."""
        s = _capi.Stats()
        s.struct_size = ctypes.sizeof(s)
        if _capi.lib.speechface_stream_stats(self._handle(), ctypes.byref(s)) < 0:
            _raise_last("stats failed")
        return {name: getattr(s, name) for name, _ in _capi.Stats._fields_[1:]}

    def close(self) -> None:
        """Frees the stream (also on garbage collection and at the end of a ``with`` block)."""
        h, self._h = getattr(self, "_h", None), None
        if h and _capi is not None and _capi.lib is not None:
            _capi.lib.speechface_stream_destroy(h)

    def _handle(self):
        if not self._h:
            raise Error(Error.STATE, "the stream is closed")
        return self._h

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        self.close()


def analyze(samples: "np.typing.ArrayLike", rate: float, model: Optional[Model] = None, **options) -> Frames:
    """Frames for a whole recording, as the live engine makes them (causal, no text).

    Parameters
    ----------
    samples : array_like
        Mono float or int16 samples.
    rate : float
        Their rate in Hz (8000 to 192000).
    model : Model, optional
        Default: the built-in model.
    **options
        `Stream`'s options (``max_candidates``, ``smoother_ms``, ``controls``, ``low_latency``, ...).

    Returns
    -------
    Frames
        Every frame, from pose 0 to the end of the audio (the smoother flushed).
    """
    a = _as_samples(samples)
    if a.size == 0:
        raise Error(Error.ARGUMENT, "no samples to analyse")
    block = 4096  # pushed and popped a block at a time: the queue never holds more than one
    out = []
    with Stream(model, rate, **options) as s:
        for i in range(0, a.size, block):
            s.push(a[i:i + block])
            out.extend(s)
        s.finish()
        out.extend(s)
        frames = Frames.from_records(out, s.model)
        frames.duration_s = a.size / float(rate)  # the audio's length (Frames.cues ends there)
        return frames
