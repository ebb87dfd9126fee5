"""The C API of include/speechface/speechface.h through ctypes: the library, its structs, its calls.

The library is the one inside this package (``_lib/``, put there when the wheel is built), else the
one named by ``SPEECHFACE_LIBRARY``, else the system's (``ctypes.util.find_library("speechface")``).
ctypes releases the GIL for the length of every call, so a push on one thread and a pop on another
run at once, as the C API allows.
"""
import ctypes
import ctypes.util
import os
import sys

MAX_PCS = 64
MAX_POINT_COORDS = 192
NUM_CONTROLS = 17
NAMES = {"arkit": 0, "vrm1": 1, "vrm0": 2}
N_BLENDSHAPES = 12  # controls 0..11 are ARKit blendshapes, 12..16 the VRM visemes


class Frame(ctypes.Structure):
    _fields_ = [
        ("struct_size", ctypes.c_uint32),
        ("index", ctypes.c_int64),
        ("pose_time_s", ctypes.c_double),
        ("capture_time_s", ctypes.c_double),
        ("emit_time_s", ctypes.c_double),
        ("speech", ctypes.c_int32),
        ("energy_db", ctypes.c_double),
        ("aperture_mm", ctypes.c_double),
        ("n_pcs", ctypes.c_int32),
        ("n_coords", ctypes.c_int32),
        ("pcs", ctypes.c_double * MAX_PCS),
        ("points", ctypes.c_double * MAX_POINT_COORDS),
        ("has_controls", ctypes.c_int32),
        ("controls", ctypes.c_float * NUM_CONTROLS),
    ]


class Options(ctypes.Structure):
    _fields_ = [
        ("struct_size", ctypes.c_uint32),
        ("max_candidates", ctypes.c_int32),
        ("smoother_ms", ctypes.c_double),
        ("controls", ctypes.c_int32),
        ("speech_threshold_db", ctypes.c_double),
        ("queue_blocks", ctypes.c_int32),
        ("low_latency", ctypes.c_int32),
    ]


class Stats(ctypes.Structure):
    _fields_ = [
        ("struct_size", ctypes.c_uint32),
        ("frames_out", ctypes.c_uint64),
        ("audio_blocks_dropped", ctypes.c_uint64),
        ("samples_analysed", ctypes.c_int64),
        ("compute_mean_ms", ctypes.c_double),
        ("compute_max_ms", ctypes.c_double),
        ("latency_p50_ms", ctypes.c_double),
        ("latency_p99_ms", ctypes.c_double),
    ]


def _library_path():
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_lib")
    name = {"win32": "speechface.dll", "darwin": "libspeechface.dylib"}.get(sys.platform, "libspeechface.so.0")
    if os.environ.get("SPEECHFACE_LIBRARY"):
        return os.environ["SPEECHFACE_LIBRARY"]
    if os.path.exists(os.path.join(here, name)):
        return os.path.join(here, name)
    found = ctypes.util.find_library("speechface")
    if not found:
        raise OSError("speechface: no libspeechface in the package (%s), in SPEECHFACE_LIBRARY or on the system" % here)
    return found


def _load():
    lib = ctypes.CDLL(_library_path())
    P, I, D, S, V = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_char_p, None
    sig = {
        "speechface_version": (S, []),
        "speechface_last_error": (S, []),
        "speechface_last_error_code": (I, []),
        "speechface_strerror": (S, [I]),
        "speechface_model_builtin": (P, []),
        "speechface_model_load": (P, [S]),
        "speechface_model_load_memory": (P, [ctypes.c_char_p, ctypes.c_size_t, S]),
        "speechface_model_free": (V, [P]),
        "speechface_model_n_coords": (I, [P]),
        "speechface_model_coord_name": (S, [P, I]),
        "speechface_model_supports_control": (I, [P, I]),
        "speechface_control_name": (S, [I, I]),
        "speechface_options_default": (V, [ctypes.POINTER(Options)]),
        "speechface_stream_create": (P, [P, D, ctypes.POINTER(Options)]),
        "speechface_stream_push": (I, [P, ctypes.POINTER(ctypes.c_float), ctypes.c_size_t]),
        "speechface_stream_pop": (I, [P, ctypes.POINTER(Frame)]),
        "speechface_stream_finish": (I, [P]),
        "speechface_stream_latency_budget_ms": (D, [P]),
        "speechface_stream_stats": (I, [P, ctypes.POINTER(Stats)]),
        "speechface_stream_destroy": (V, [P]),
    }
    for name, (res, args) in sig.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    return lib


lib = _load()
