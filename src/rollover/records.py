"""Gait records as plain data: the GaitResult message layout (nested dict) a Gait becomes.

One place turns a core `Gait` into the fields of rollover_interfaces/msg/GaitResult, so the bag
writer, the sweep, and the ROS adapters all publish the same numbers. ROS-free.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import Status
from .gait import Gait
from .params import Params


def params_fields(p: Params) -> dict[str, Any]:
    """BipedParams fields (explicit values, use_defaults false). SI units, slope rad."""
    return {"use_defaults": False, "hip_mass": p.M, "foot_mass": p.m, "foot_mass_offset": p.l,
            "stiffness": p.k, "damping": p.b, "natural_leg_length": p.Lnat, "slope": p.slope, "gravity": p.g}


def gait_result(g: Gait, stamp_ns: int = 0, frame_id: str = "") -> dict[str, Any]:
    """The GaitResult message of a gait, as a nested dict (every array full length)."""
    eig = np.asarray(g.eigenvalues, dtype=complex)
    fp = np.asarray(g.fixed_point, dtype=float)
    if fp.shape != (8,) or not g.found:
        fp = np.full(8, math.nan)             # no gait: no fixed point (GaitResult.msg)
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return {
        "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame_id},
        "foot": {"ra": float(g.params.ra), "rb": float(g.params.rb)},
        "params": params_fields(g.params),
        "found": bool(g.found), "stable": bool(g.stable),
        "fixed_point": [float(v) for v in fp],
        "eigenvalues_real": [float(z.real) for z in eig], "eigenvalues_imag": [float(z.imag) for z in eig],
        "max_abs_eigenvalue": float(g.max_abs_eigenvalue), "velocity": float(g.velocity),
        "step_length": float(g.step_length), "step_period": float(g.step_period), "cot": float(g.cot),
        "peak_grf": float(g.peak_grf), "peak_grf_normalized": float(g.peak_grf_normalized) if g.found else math.nan,
        "required_friction": float(g.required_friction), "iterations": int(min(max(g.iterations, 0), 2**32 - 1)),
        "residual": float(g.residual), "status": int(g.status), "message": str(g.message),
    }


def gait_from_row(row: dict[str, Any], base: Params) -> Gait:
    """A Gait rebuilt from a bag row (rollover.bags.flatten_gait) on the biped `base`: enough to
    resume a sweep (status, fixed point, eigenvalues, the scalars)."""
    p = base.replace(ra=float(row["ra"]), rb=float(row["rb"]), slope=float(row["slope"]))
    eig = np.asarray(row.get("eigenvalues") or [], dtype=complex)
    def f(name: str) -> float:
        v = row.get(name)
        return math.nan if v is None else float(v)
    return Gait(params=p, found=bool(row["found"]), status=Status(int(row["status"])), message=str(row.get("message", "")),
                fixed_point=np.asarray(row.get("fixed_point") or [math.nan] * 8, dtype=float), eigenvalues=eig,
                iterations=int(row.get("iterations") or 0), residual=f("residual"), velocity=f("velocity"),
                step_length=f("step_length"), step_period=f("step_period"), cot=f("cot"), peak_grf=f("peak_grf"),
                required_friction=f("required_friction"))
