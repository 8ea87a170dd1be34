"""Conversions between the core's records and rollover_interfaces messages. No physics here.

- `params_from_msg(foot, biped)`: FootShape + BipedParams -> `rollover.params.Params`. A BipedParams
  field left at 0 means the Table I default of that field (`use_defaults` means all of them), as
  BipedParams.msg documents; the foot shape is taken as given (ra = rb = 0 is a point foot). Invalid
  values raise `rollover.errors.ParameterError` with the core's message (negative, NaN, inf, uphill
  slope, unphysical masses, radii longer than the leg ...).
- `params_to_msg(params)`, `foot_to_msg(params)`: the filled-in BipedParams (use_defaults false,
  no zeros) and the FootShape.
- `gait_to_dict(gait)` / `gait_to_msg(gait)`: a `rollover.gait.Gait` -> GaitResult fields / message
  (the fields come from the core's `rollover.records.gait_result`). `fill_result` always builds the
  arrays with their exact lengths (fixed_point: 8 floats; rosidl does not check lengths in Jazzy
  unless ROS_PYTHON_CHECK_FIELDS=1, and a short list serializes garbage).
- `invalid_result(...)`, `error_result(...)`: GaitResults for requests rejected before the core ran.

SI units throughout (kg, m, N/m, N s/m, rad, m/s^2). Degrees never appear here.
"""
from __future__ import annotations

import math
import time
from typing import Any, Mapping, Sequence

import numpy as np

from rollover.errors import ParameterError, Status
from rollover.params import Params

# BipedParams field -> Params attribute
BIPED_FIELDS: dict[str, str] = {
    "hip_mass": "M",
    "foot_mass": "m",
    "foot_mass_offset": "l",
    "stiffness": "k",
    "damping": "b",
    "natural_leg_length": "Lnat",
    "slope": "slope",
    "gravity": "g",
}

STATE_SIZE = 8
# count_by_status needs a slot for every core status (the core has SWING_FELL_BACK = 11, which
# GaitResult.msg does not name), so size it from both.
N_STATUS = max(int(max(Status)) + 1, 11)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    return float(value)


def params_from_values(ra: Any, rb: Any, biped: Mapping[str, Any] | None = None,
                       use_defaults: bool = False) -> Params:
    """Params from a foot shape and BipedParams-named values (0 or missing -> Table I default)."""
    kwargs: dict[str, float] = {"ra": _number("ra", ra), "rb": _number("rb", rb)}
    if not use_defaults:
        for field, attr in BIPED_FIELDS.items():
            v = _number(field, (biped or {}).get(field, 0.0))
            if v != 0.0:   # NaN too: the core rejects it
                kwargs[attr] = v
    return Params(**kwargs)


def biped_dict(biped: Any) -> dict[str, Any]:
    """A BipedParams message (or mapping) -> {field: value} for the physical fields."""
    if isinstance(biped, Mapping):
        return {f: biped.get(f, 0.0) for f in BIPED_FIELDS}
    return {f: getattr(biped, f) for f in BIPED_FIELDS}


def params_from_msg(foot: Any, biped: Any) -> Params:
    """FootShape + BipedParams (messages or mappings) -> Params; raises ParameterError."""
    ra = foot["ra"] if isinstance(foot, Mapping) else foot.ra
    rb = foot["rb"] if isinstance(foot, Mapping) else foot.rb
    use_defaults = bool(biped.get("use_defaults", False) if isinstance(biped, Mapping) else biped.use_defaults)
    return params_from_values(ra, rb, biped_dict(biped), use_defaults)


def biped_params_dict(p: Params) -> dict[str, Any]:
    """BipedParams fields of p, filled in (use_defaults false)."""
    out: dict[str, Any] = {"use_defaults": False}
    out.update({field: float(getattr(p, attr)) for field, attr in BIPED_FIELDS.items()})
    return out


def params_to_msg(p: Params):
    """The filled-in BipedParams message of p (use_defaults false, no zeros)."""
    from rollover_interfaces.msg import BipedParams
    return BipedParams(**biped_params_dict(p))


def foot_to_msg(p: Params):
    """The FootShape message of p."""
    from rollover_interfaces.msg import FootShape
    return FootShape(ra=float(p.ra), rb=float(p.rb))


def _floats(values: Any, n: int | None = None) -> list[float]:
    out = [float(v) for v in np.asarray(values, dtype=float).ravel()]
    if n is not None and len(out) != n:
        raise ValueError(f"expected {n} numbers, got {len(out)}")
    return out


def gait_to_dict(gait: Any) -> dict[str, Any]:
    """GaitResult fields of a core Gait (header excluded): the core's one definition of the
    record, `rollover.records.gait_result`, so services, sweeps and bags carry the same numbers."""
    from rollover.records import gait_result
    d = dict(gait_result(gait))
    d.pop("header", None)
    return d


def fill_result(msg: Any, d: Mapping[str, Any], stamp_ns: int | None = None) -> Any:
    """Fill a GaitResult message from a GaitResult dict (as gait_to_dict returns)."""
    from rollover_interfaces.msg import BipedParams, FootShape
    ns = time.time_ns() if stamp_ns is None else int(stamp_ns)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.header.frame_id = ""
    foot, params = d.get("foot", {}), d.get("params", {})
    msg.foot = FootShape(ra=float(foot.get("ra", 0.0)), rb=float(foot.get("rb", 0.0)))
    msg.params = BipedParams(use_defaults=bool(params.get("use_defaults", False)),
                             **{f: float(params.get(f, 0.0)) for f in BIPED_FIELDS})
    msg.found = bool(d.get("found", False))
    msg.stable = bool(d.get("stable", False))
    fp = d.get("fixed_point")
    msg.fixed_point = np.array(_floats(fp, STATE_SIZE) if fp is not None else [0.0] * STATE_SIZE)
    msg.eigenvalues_real = _floats(d.get("eigenvalues_real", []))
    msg.eigenvalues_imag = _floats(d.get("eigenvalues_imag", []))
    if len(msg.eigenvalues_real) != len(msg.eigenvalues_imag):
        raise ValueError("eigenvalues_real and eigenvalues_imag differ in length")
    for name in ("max_abs_eigenvalue", "velocity", "step_length", "step_period", "cot", "peak_grf",
                 "peak_grf_normalized", "required_friction", "residual"):
        setattr(msg, name, float(d.get(name, math.nan)))
    msg.iterations = int(max(0, min(int(d.get("iterations", 0)), 2**32 - 1)))
    msg.status = int(d.get("status", int(Status.INTERNAL_ERROR)))
    msg.message = str(d.get("message", ""))
    return msg


def gait_to_msg(gait: Any, stamp_ns: int | None = None):
    """A core Gait -> GaitResult message (header stamp: stamp_ns or now, wall clock)."""
    from rollover_interfaces.msg import GaitResult
    return fill_result(GaitResult(), gait_to_dict(gait), stamp_ns)


def rejected_dict(foot: Any, biped: Any, status: Status, message: str) -> dict[str, Any]:
    """A GaitResult dict for a request the core never saw: inputs echoed as given, status, message."""
    def num(v: Any) -> float:
        try:
            return float(v)
        except (TypeError, ValueError):
            return math.nan
    fd = foot if isinstance(foot, Mapping) else {"ra": getattr(foot, "ra", 0.0), "rb": getattr(foot, "rb", 0.0)}
    bd = biped_dict(biped) if biped is not None else {}
    use_defaults = bool(biped.get("use_defaults", False) if isinstance(biped, Mapping)
                        else getattr(biped, "use_defaults", False))
    return {
        "foot": {"ra": num(fd.get("ra", 0.0)), "rb": num(fd.get("rb", 0.0))},
        "params": {"use_defaults": use_defaults, **{f: num(v) for f, v in bd.items()}},
        "found": False, "stable": False, "fixed_point": [0.0] * STATE_SIZE,
        "eigenvalues_real": [], "eigenvalues_imag": [],
        "max_abs_eigenvalue": math.nan, "velocity": math.nan, "step_length": math.nan,
        "step_period": math.nan, "cot": math.nan, "peak_grf": math.nan,
        "peak_grf_normalized": math.nan, "required_friction": math.nan,
        "iterations": 0, "residual": math.nan, "status": int(status), "message": message,
    }


def state_vector(values: Sequence[Any], what: str = "state") -> np.ndarray:
    """8 finite numbers -> array, else ParameterError naming `what`."""
    try:
        arr = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be 8 numbers") from None
    if arr.shape != (STATE_SIZE,):
        raise ParameterError(f"{what} must be 8 numbers (theta, psi, L1, L2 and their rates), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{what} must be finite, got {arr.tolist()}")
    return arr

