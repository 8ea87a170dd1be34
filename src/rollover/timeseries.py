"""Saving a simulated Trajectory: a rosbag2-layout bag (the simulator node's topics), .npz or .csv."""
from __future__ import annotations

import pathlib

import numpy as np

from .simulate import Trajectory

COLUMNS = ("t", "step", "phase", "stance_leg", "theta", "psi", "L1", "L2", "theta_d", "psi_d", "L1_d", "L2_d",
           "F_stance_x", "F_stance_y", "F_swing_x", "F_swing_y", "x0", "hip_x",
           "kinetic", "elastic", "gravitational", "dissipated", "total")


def table(tr: Trajectory) -> np.ndarray:
    return np.column_stack([tr.t, tr.step, tr.phase, tr.stance_leg, tr.x, tr.grf_stance, tr.grf_swing, tr.x0,
                            tr.hip_x, tr.kinetic, tr.elastic, tr.gravitational, tr.dissipated, tr.total])


def save(tr: Trajectory, out: str, rate_hz: float = 1000.0) -> pathlib.Path:
    path = pathlib.Path(out)
    if path.suffix == ".npz":
        np.savez_compressed(path, columns=np.array(COLUMNS), data=table(tr),
                            events=np.array([(e.kind, e.time, e.step, e.foot) for e in tr.events], dtype=object))
        return path
    if path.suffix == ".csv":
        np.savetxt(path, table(tr), delimiter=",", header=",".join(COLUMNS), comments="")
        return path
    from .simbag import write_trajectory
    return write_trajectory(tr, path, rate_hz)
