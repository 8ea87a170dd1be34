"""The simulated walker's topics as plain message dicts (ROS-free), shared by the simulator node
and `rollover simulate --out BAG`, so a live recording and an offline bag are the same data.

Frames: forces and positions are in the slope frame `slope` (x along the slope, downhill
forward; y normal to it); markers are drawn in `world` (x horizontal, z up; the slope frame turned
by the slope angle a about the world y axis... drawn in the x-z plane). Stamps are simulated time.
Units SI; angles rad.
"""
from __future__ import annotations

import math
from typing import Any, Iterator

import numpy as np

from . import foot
from .params import Params
from .simulate import LEFT, RIGHT, Trajectory
from .step import positions

JOINT_NAMES = ["left_hip", "right_hip", "left_leg", "right_leg"]
TOPIC_JOINTS = "/walker/joint_states"
TOPIC_GRF = {LEFT: "/walker/grf/left", RIGHT: "/walker/grf/right"}
TOPIC_EVENTS = "/walker/events"
TOPIC_ENERGY = "/walker/energy"
TOPIC_MARKERS = "/walker/markers"
TYPE_JOINTS = "sensor_msgs/msg/JointState"
TYPE_WRENCH = "geometry_msgs/msg/WrenchStamped"
TYPE_EVENT = "rollover_interfaces/msg/GaitEvent"
TYPE_ENERGY = "rollover_interfaces/msg/WalkerEnergy"
TYPE_MARKERS = "visualization_msgs/msg/MarkerArray"
EVENT_CODES = {"heel_strike": 0, "toe_off": 1, "fall": 2, "reset": 3}
SLOPE_FRAME = "slope"
WORLD_FRAME = "world"


def stamp(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_state(t: float, phys: dict[str, np.ndarray], i: int, params: Params) -> dict[str, Any]:
    """JointState: hip angles (rad, foot ahead of the hip > 0), leg lengths (m), rates, and as the
    legs' effort the spring-damper force pushing the leg longer, N (hips: 0, no actuation)."""
    def leg_force(side: str) -> float:
        return float(-params.k * (phys[f"{side}_length"][i] - params.Lnat) - params.b * phys[f"{side}_length_rate"][i])
    return {
        "header": {"stamp": stamp(t), "frame_id": ""},
        "name": JOINT_NAMES,
        "position": [float(phys["left_angle"][i]), float(phys["right_angle"][i]),
                     float(phys["left_length"][i]), float(phys["right_length"][i])],
        "velocity": [float(phys["left_rate"][i]), float(phys["right_rate"][i]),
                     float(phys["left_length_rate"][i]), float(phys["right_length_rate"][i])],
        "effort": [0.0, 0.0, leg_force("left"), leg_force("right")],
    }


def wrench(t: float, f: np.ndarray) -> dict[str, Any]:
    """Ground reaction force on one foot, N, in the slope frame (x along, y normal); no torque."""
    return {"header": {"stamp": stamp(t), "frame_id": SLOPE_FRAME},
            "wrench": {"force": {"x": float(f[0]), "y": float(f[1]), "z": 0.0},
                       "torque": {"x": 0.0, "y": 0.0, "z": 0.0}}}


def energy(t: float, kinetic: float, elastic: float, gravitational: float, dissipated: float) -> dict[str, Any]:
    return {"header": {"stamp": stamp(t), "frame_id": ""}, "kinetic": float(kinetic), "elastic": float(elastic),
            "gravitational": float(gravitational), "dissipated": float(dissipated),
            "total": float(kinetic + elastic + gravitational + dissipated)}


def event(kind: str, t: float, foot_: int, step: int, state: np.ndarray, message: str = "",
          dissipated: float = math.nan, hip_x: float = math.nan, impact_loss: float = 0.0) -> dict[str, Any]:
    """GaitEvent: what happened, to which foot, when; the state, the energy dissipated since the
    reset (J) and the hip position along the slope (m) at that instant."""
    st = np.asarray(state, dtype=float)
    st = st if st.shape == (8,) else np.full(8, math.nan)
    return {"header": {"stamp": stamp(t), "frame_id": ""}, "event": EVENT_CODES[kind], "foot": int(foot_),
            "step_index": int(step), "time": float(t), "state": [float(v) for v in st],
            "dissipated": float(dissipated), "impact_loss": float(impact_loss), "hip_x": float(hip_x),
            "message": message}


def _event_msg(e) -> dict[str, Any]:
    return event(e.kind, e.time, e.foot, e.step, e.state, e.message, e.dissipated, e.hip_x, e.impact_loss)


def _to_world(params: Params, pts: np.ndarray) -> list[dict[str, float]]:
    """Slope-frame points (2, n) -> world Points in the x-z plane (downhill to +x for a < 0)."""
    ca, sa = math.cos(params.slope), math.sin(params.slope)
    X = pts[0] * ca - pts[1] * sa
    Y = pts[0] * sa + pts[1] * ca
    return [{"x": float(a), "y": 0.0, "z": float(b)} for a, b in zip(X, Y)]


def _marker(t: float, ns: str, mid: int, mtype: int, points: list, scale: float, rgba: tuple) -> dict[str, Any]:
    return {"header": {"stamp": stamp(t), "frame_id": WORLD_FRAME}, "ns": ns, "id": mid, "type": mtype,
            "action": 0, "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "scale": {"x": scale, "y": scale, "z": scale},
            "color": dict(zip("rgba", map(float, rgba))), "frame_locked": False, "points": points}


def markers(t: float, params: Params, x: np.ndarray, x0: float, stance_leg: int) -> dict[str, Any]:
    """MarkerArray of the walker: legs (lines), feet (their ellipses), masses (spheres), the slope."""
    pos = positions(params, x, x0)
    H, P1, C2, P2 = (pos[n] for n in ("hip", "m1", "c2", "m2"))
    ra, rb = params.ra, params.rb
    cx1, cy1 = foot.centre(ra, rb, x[0], x0)
    foot1 = foot.outline(ra, rb, float(x[0]), x0)
    # swing foot outline: same ellipse at angle -psi centred at C2
    f2 = foot.outline(ra, rb, -float(x[1]), 0.0)
    f2 = f2 - np.array([[float(foot.centre(ra, rb, -x[1])[0])], [float(foot.centre(ra, rb, -x[1])[1])]]) + C2.reshape(2, 1)
    colours = {LEFT: (0.1, 0.4, 0.9, 1.0), RIGHT: (0.9, 0.3, 0.1, 1.0)}
    c_st, c_sw = colours[stance_leg], colours[1 - stance_leg]
    # SPHERE (2), LINE_STRIP (4), LINE_LIST (5)
    ms = [
        _marker(t, "legs", 0, 5, _to_world(params, np.column_stack([[float(cx1), float(cy1)], H.ravel()])), 0.02, c_st),
        _marker(t, "legs", 1, 5, _to_world(params, np.column_stack([H.ravel(), C2.ravel()])), 0.02, c_sw),
        _marker(t, "feet", 0, 4, _to_world(params, foot1), 0.01, c_st),
        _marker(t, "feet", 1, 4, _to_world(params, f2), 0.01, c_sw),
        _marker(t, "masses", 0, 2, _to_world(params, H.reshape(2, 1)), 0.12, (0.2, 0.2, 0.2, 1.0)),
        _marker(t, "masses", 1, 2, _to_world(params, P1.reshape(2, 1)), 0.05, c_st),
        _marker(t, "masses", 2, 2, _to_world(params, P2.reshape(2, 1)), 0.05, c_sw),
        _marker(t, "slope", 0, 4, _to_world(params, np.array([[x0 - 3.0, x0 + 3.0], [0.0, 0.0]])), 0.01, (0.3, 0.6, 0.3, 1.0)),
    ]
    for m in ms[4:7]:     # spheres are placed by their pose
        p = m["points"][0]
        m["pose"]["position"] = dict(p)
        m["points"] = []
    return {"markers": ms}


def published_samples(tr: Trajectory, rate_hz: float) -> np.ndarray:
    """Indices of the samples the simulator node publishes: those on each step's sampling grid
    (1/rate_hz from the step start), strictly later than the last one by half a period. The
    core's extra samples at heel strike and toe-off are not published as samples; they are the
    GaitEvents."""
    starts = np.concatenate([[0.0], np.cumsum([s.t_to for s in tr.steps if s.ok])])
    local = tr.t - starts[np.minimum(tr.step, len(starts) - 1)]
    on_grid = np.abs(local * rate_hz - np.round(local * rate_hz)) < 1e-6
    keep, last = [], -math.inf
    for i in np.flatnonzero(on_grid):
        if tr.t[i] > last + 0.5 / rate_hz:
            keep.append(i)
            last = tr.t[i]
    return np.asarray(keep, dtype=int)


def trajectory_messages(tr: Trajectory, rate_hz: float, marker_rate_hz: float = 30.0
                        ) -> Iterator[tuple[str, str, float, dict]]:
    """(topic, type, time s, message dict) of a whole trajectory in time order, as the simulator
    node publishes it: the samples of `published_samples`, the events, markers at marker_rate_hz.
    Gravitational energy is counted from the start (WalkerEnergy.msg)."""
    phys = tr.physical()
    ev = sorted(tr.events, key=lambda e: e.time)
    ei = 0
    next_marker = 0.0
    idx = published_samples(tr, rate_hz)
    vg0 = float(tr.gravitational[0]) if len(tr.t) else 0.0
    if len(tr.t):       # the episode starts with a RESET, as the node's does
        yield TOPIC_EVENTS, TYPE_EVENT, 0.0, event("reset", 0.0, LEFT, 0, tr.x[0], "reset", 0.0,
                                                   float(tr.hip_x[0]))
    for i in idx:
        t = float(tr.t[i])
        while ei < len(ev) and ev[ei].time <= t + 1e-12:
            e = ev[ei]
            yield TOPIC_EVENTS, TYPE_EVENT, e.time, _event_msg(e)
            ei += 1
        yield TOPIC_JOINTS, TYPE_JOINTS, t, joint_state(t, phys, i, tr.params)
        yield TOPIC_GRF[LEFT], TYPE_WRENCH, t, wrench(t, phys["grf_left"][i])
        yield TOPIC_GRF[RIGHT], TYPE_WRENCH, t, wrench(t, phys["grf_right"][i])
        yield TOPIC_ENERGY, TYPE_ENERGY, t, energy(t, tr.kinetic[i], tr.elastic[i], tr.gravitational[i] - vg0,
                                                   tr.dissipated[i])
        if marker_rate_hz > 0 and t >= next_marker - 1e-12:
            yield TOPIC_MARKERS, TYPE_MARKERS, t, markers(t, tr.params, tr.x[i], float(tr.x0[i]), int(tr.stance_leg[i]))
            next_marker += 1.0 / marker_rate_hz
    for e in ev[ei:]:
        yield TOPIC_EVENTS, TYPE_EVENT, e.time, _event_msg(e)
