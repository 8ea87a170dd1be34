"""ctypes bindings of the compiled step map (native/rollover_native.c).

Owns the layout of the option and output vectors (mirrors native/rollover_native.h) and the
conversion of numpy arrays to C pointers. Nothing here knows physics.
"""
from __future__ import annotations

import ctypes
import importlib.machinery
import os
import pathlib

import numpy as np

_HERE = pathlib.Path(__file__).resolve().parent

# option vector (OPT_* in rollover_native.h)
(OPT_RTOL, OPT_ATOL, OPT_TMAX_SSP, OPT_TMAX_DSP, OPT_MIN_HIP, OPT_BAUMGARTE, OPT_H0, OPT_HMAX, OPT_SAMPLE_DT,
 OPT_IMPULSE_TOL) = range(10)
OPT_SIZE = 10
# output vector (OUT_* in rollover_native.h)
OUT_STATUS, OUT_X_NEXT, OUT_T_HS, OUT_T_TO = 0, 1, 9, 10
OUT_X_HS_MINUS, OUT_X_HS_PLUS, OUT_X_TO = 11, 19, 27
OUT_LAMBDA2, OUT_LAMBDA1, OUT_DE_IMPACT, OUT_EDAMP_SSP, OUT_EDAMP_TOTAL = 35, 37, 39, 40, 41
OUT_PEAK_N2, OUT_PEAK_N_STANCE, OUT_MAX_FRICTION, OUT_MIN_GAP = 42, 43, 44, 45
OUT_N1_POST, OUT_N2_POST, OUT_NSTEPS, OUT_NRHS, OUT_FAIL_TIME = 46, 47, 48, 49, 50
OUT_SIZE = 51
SAMPLE_WIDTH = 15
PHASE_SSP, PHASE_DSP = 0, 1


def _load() -> ctypes.CDLL:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = _HERE / f"_native{suffix}"
        if path.exists():
            return ctypes.CDLL(str(path))
    raise ImportError(f"the compiled step map (_native*.so) is missing in {_HERE}: "
                      "install the package (pip install -e .) to build it")


_lib = _load()
_dp = ctypes.POINTER(ctypes.c_double)
_ip = ctypes.POINTER(ctypes.c_int)
_lib.rollover_step.argtypes = [_dp, _dp, _dp, _dp, _dp, ctypes.c_int, _ip]
_lib.rollover_step.restype = ctypes.c_int
_lib.rollover_eval.argtypes = [_dp, _dp, ctypes.c_int, _dp, _dp, _dp]
_lib.rollover_eval.restype = ctypes.c_int
_lib.rollover_step_many.argtypes = [_dp, _dp, ctypes.c_int, _dp, _dp, _ip, ctypes.c_int]
_lib.rollover_step_many.restype = ctypes.c_int


def _ptr(a: np.ndarray) -> ctypes._Pointer:
    return a.ctypes.data_as(_dp)


def options(rtol: float = 1e-10, atol: float = 1e-11, tmax_ssp: float = 3.0, tmax_dsp: float = 1.0,
            min_hip: float = 0.4, baumgarte: float = 20.0, h0: float = 1e-3, hmax: float = 0.05,
            sample_dt: float = 0.0, impulse_tol: float = 1e-3) -> np.ndarray:
    """The integrator's option vector. Times in s, heights in m, Baumgarte constant in 1/s;
    impulse_tol: a trailing-foot heel-strike impulse below -impulse_tol |Lambda2| fails the step."""
    o = np.zeros(OPT_SIZE)
    o[[OPT_RTOL, OPT_ATOL, OPT_TMAX_SSP, OPT_TMAX_DSP, OPT_MIN_HIP, OPT_BAUMGARTE, OPT_H0, OPT_HMAX,
       OPT_SAMPLE_DT, OPT_IMPULSE_TOL]] = [rtol, atol, tmax_ssp, tmax_dsp, min_hip, baumgarte, h0, hmax,
                                           sample_dt, impulse_tol]
    return o


def step(P: np.ndarray, opt: np.ndarray, x: np.ndarray, sample_cap: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """One step from x (8). Returns (out vector, samples array (n, SAMPLE_WIDTH))."""
    P = np.ascontiguousarray(P, dtype=float)
    opt = np.ascontiguousarray(opt, dtype=float)
    xin = np.ascontiguousarray(x, dtype=float)
    out = np.zeros(OUT_SIZE)
    n = ctypes.c_int(0)
    if sample_cap > 0:
        buf = np.zeros((sample_cap, SAMPLE_WIDTH))
        _lib.rollover_step(_ptr(P), _ptr(opt), _ptr(xin), _ptr(out), _ptr(buf), sample_cap, ctypes.byref(n))
        return out, buf[: n.value]
    _lib.rollover_step(_ptr(P), _ptr(opt), _ptr(xin), _ptr(out), None, 0, ctypes.byref(n))
    return out, np.zeros((0, SAMPLE_WIDTH))


def threads() -> int:
    """Threads for batches of step maps: ROLLOVER_THREADS if set, else the cores this process may use."""
    env = os.environ.get("ROLLOVER_THREADS")
    if env:
        try:
            return max(1, min(16, int(env)))
        except ValueError:
            pass
    return max(1, min(16, len(os.sched_getaffinity(0))))


def step_many(P: np.ndarray, opt: np.ndarray, X: np.ndarray, nthreads: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Step maps of many states X (n, 8): (next states (n, 8), statuses (n,)), on `nthreads` threads."""
    P = np.ascontiguousarray(P, dtype=float)
    opt = np.ascontiguousarray(opt, dtype=float)
    X = np.ascontiguousarray(X, dtype=float)
    Y = np.zeros_like(X)
    st = np.zeros(len(X), dtype=np.intc)
    _lib.rollover_step_many(_ptr(P), _ptr(opt), len(X), _ptr(X), _ptr(Y), st.ctypes.data_as(_ip),
                            threads() if nthreads is None else nthreads)
    return Y, st


def evaluate(P: np.ndarray, opt: np.ndarray, phase: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Right-hand side dy (9) and aux (F1x, F1y, F2x, F2y, gap, hip height) at one state."""
    P = np.ascontiguousarray(P, dtype=float)
    opt = np.ascontiguousarray(opt, dtype=float)
    xin = np.ascontiguousarray(x, dtype=float)
    dy = np.zeros(9)
    aux = np.zeros(6)
    rc = _lib.rollover_eval(_ptr(P), _ptr(opt), phase, _ptr(xin), _ptr(dy), _ptr(aux))
    return dy, aux, rc
