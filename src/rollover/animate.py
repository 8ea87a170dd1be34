"""The walker drawn from a simulate bag (or a recording of the simulator node) as a GIF or MP4.

``animate(bag, out)`` draws, per frame, the legs, the semielliptical feet, the hip and foot masses
and the slope, with a camera following the hip. Frames come from ``/walker/markers`` (world frame,
x horizontal, z up: the points are drawn as they are); a bag without markers is drawn from
``/walker/joint_states`` and ``/walker/events`` with the biped parameters of
``/rollover/sim_info``. Playback is in real (simulated) time. GIF via Pillow (no extra
dependency); ``.mp4`` needs ffmpeg on the PATH. ROS-free.
"""
from __future__ import annotations

import bisect
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .bags import read_messages

__all__ = ["Frame", "animate", "load_frames"]

MARKERS_TOPIC = "/walker/markers"
JOINTS_TOPIC = "/walker/joint_states"
EVENTS_TOPIC = "/walker/events"
SIM_INFO_TOPIC = "/rollover/sim_info"
HEEL_STRIKE, TOE_OFF, FALL = 0, 1, 2
_LEFT_RGB, _RIGHT_RGB = (0.1, 0.4, 0.9), (0.9, 0.3, 0.1)


class Frame(dict):
    """One drawable walker pose (world x-z, m): t (s); legs, feet: lists of (n, 2) arrays with
    their RGB colours leg_colours/foot_colours; masses: list of (x, z, radius, rgb); slope: (2, 2)."""


def _stamp_s(msg: Mapping[str, Any], fallback_ns: int) -> float:
    st = msg.get("header", {}).get("stamp")
    if st:
        return int(st.get("sec", 0)) + 1e-9 * int(st.get("nanosec", 0))
    return fallback_ns * 1e-9


def _xz(points: Sequence[Mapping[str, float]]) -> np.ndarray:
    return np.array([[p["x"], p["z"]] for p in points], dtype=float).reshape(-1, 2)


def _frame_from_markers(t: float, array: Mapping[str, Any]) -> Frame:
    f = Frame(t=t, legs=[], leg_colours=[], feet=[], foot_colours=[], masses=[], slope=None)
    for m in sorted(array.get("markers", []), key=lambda m: (m["ns"], m["id"])):
        rgb = (m["color"]["r"], m["color"]["g"], m["color"]["b"])
        if m["ns"] == "legs":
            f["legs"].append(_xz(m["points"]))
            f["leg_colours"].append(rgb)
        elif m["ns"] == "feet":
            f["feet"].append(_xz(m["points"]))
            f["foot_colours"].append(rgb)
        elif m["ns"] == "masses":
            pos = m["pose"]["position"]
            pts = m.get("points") or []
            x, z = (pts[0]["x"], pts[0]["z"]) if pts else (pos["x"], pos["z"])
            f["masses"].append((float(x), float(z), 0.5 * float(m["scale"]["x"]), rgb))
        elif m["ns"] == "slope":
            f["slope"] = _xz(m["points"])
    return f


def _frames_from_joints(bag: Path) -> tuple[list[Frame], list[dict[str, Any]], dict[str, Any]]:
    """Poses recomputed from joint states (no markers in the bag): needs /rollover/sim_info."""
    from .params import Params
    from .step import contact_advance
    from .walker_msgs import markers

    info: dict[str, Any] = {}
    events: list[dict[str, Any]] = []
    joints: list[tuple[float, list[float]]] = []
    for m in read_messages(bag, [JOINTS_TOPIC, EVENTS_TOPIC, SIM_INFO_TOPIC]):
        if m.topic == SIM_INFO_TOPIC:
            info = json.loads(m.msg["data"])
        elif m.topic == EVENTS_TOPIC:
            events.append(dict(m.msg))
        else:
            joints.append((_stamp_s(m.msg, m.stamp_ns), list(m.msg["position"])))
    if not info.get("params"):
        raise ValueError(f"{bag}: no {MARKERS_TOPIC} and no {SIM_INFO_TOPIC} parameters to draw the walker from")
    params = Params(**info["params"])
    events.sort(key=lambda e: e["time"])
    to = [e for e in events if e["event"] == TOE_OFF]
    hs = [e for e in events if e["event"] == HEEL_STRIKE]
    to_times = [e["time"] for e in to]
    x0s = np.concatenate([[0.0], np.cumsum([float(contact_advance(params, np.asarray(e["state"], float)))
                                             for e in hs])])
    frames = []
    for t, pos in joints:
        k = bisect.bisect_left(to_times, t - 1e-12)            # the step this sample belongs to
        stance = (to[k]["foot"] if k < len(to) else (k % 2))   # toe-off foot = stance foot of the step
        la, ra_, ll, rl = pos[:4]
        st_angle, sw_angle, st_len, sw_len = (la, ra_, ll, rl) if stance == 0 else (ra_, la, rl, ll)
        x = np.array([-st_angle, sw_angle, st_len, sw_len, 0, 0, 0, 0], dtype=float)
        frames.append(_frame_from_markers(t, markers(t, params, x, float(x0s[min(k, len(x0s) - 1)]), int(stance))))
    return frames, events, info


def load_frames(bag: str | Path) -> tuple[list[Frame], list[dict[str, Any]], dict[str, Any]]:
    """All poses of a bag in time order, its events, and its sim_info (or {})."""
    bag = Path(bag)
    frames: list[Frame] = []
    events: list[dict[str, Any]] = []
    info: dict[str, Any] = {}
    for m in read_messages(bag, [MARKERS_TOPIC, EVENTS_TOPIC, SIM_INFO_TOPIC]):
        if m.topic == MARKERS_TOPIC:
            frames.append(_frame_from_markers(_stamp_s(m.msg["markers"][0] if m.msg.get("markers") else {}, m.stamp_ns),
                                              m.msg))
        elif m.topic == EVENTS_TOPIC:
            events.append(dict(m.msg))
        else:
            info = json.loads(m.msg["data"])
    if not frames:
        return _frames_from_joints(bag)
    frames.sort(key=lambda f: f["t"])
    events.sort(key=lambda e: e["time"])
    return frames, events, info


def _choose_times(frames: Sequence[Frame], events: Sequence[Mapping[str, Any]], steps: int | None,
                  fps: float, max_frames: int | None) -> tuple[np.ndarray, float]:
    """Indices of the frames to draw and the playback rate that keeps simulated time."""
    t0, t_last = frames[0]["t"], frames[-1]["t"]
    to = [e["time"] for e in events if e["event"] == TOE_OFF and t0 <= e["time"] <= t_last + 1e-9]
    budget = (max_frames - 1) / fps if max_frames else math.inf
    if steps is not None:
        if steps < 1:
            raise ValueError(f"steps must be at least 1, got {steps}")
        t_end = to[steps - 1] if len(to) >= steps else t_last
    else:   # as many whole steps as fit in max_frames at fps
        fitting = [t for t in to if t - t0 <= budget]
        t_end = fitting[-1] if fitting else min(t_last, t0 + budget)
    t_end = max(t_end, t0)
    times = np.array([f["t"] for f in frames])
    idx = np.flatnonzero((times >= t0 - 1e-9) & (times <= t_end + 1e-9))
    if idx.size > 1:   # every pose in the window once, thinned to at most fps and max_frames
        rate = (idx.size - 1) / max(times[idx[-1]] - times[idx[0]], 1e-9)
        stride = max(1, math.ceil(rate / fps - 1e-6))
        if max_frames:
            stride = max(stride, math.ceil(idx.size / max_frames))
        idx = idx[::stride]
    duration = times[idx[-1]] - times[idx[0]] if idx.size > 1 else 0.0
    play_fps = (idx.size - 1) / duration if duration > 0 else fps
    return idx, float(min(fps, play_fps))


def animate(bag_path: str | Path, out_path: str | Path, steps: int | None = None, fps: float = 30,
            max_frames: int | None = 150, dpi: int = 100) -> Path:
    """Draw the walker of a simulate bag into ``out_path`` (.gif, or .mp4 with ffmpeg).

    ``steps``: how many steps from the start (None: as many whole steps as fit in
    ``max_frames`` frames at ``fps``); longer stretches are drawn with fewer frames per second
    so that playback stays in real time. Returns the path written."""
    import matplotlib.animation as manim
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Polygon

    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 100):
        raise ValueError(f"fps must be between 1 and 100, got {fps!r}")
    out = Path(out_path)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"output must end in .gif or .mp4, not {out.name!r}")
    if suffix == ".mp4" and not manim.writers.is_available("ffmpeg"):
        raise ValueError("writing .mp4 needs ffmpeg, which is not installed: write a .gif instead")
    frames, events, info = load_frames(bag_path)
    if not frames:
        raise ValueError(f"{bag_path}: nothing to draw (no markers or joint states)")
    idx, play_fps = _choose_times(frames, events, steps, float(fps), max_frames)
    picks = [frames[i] for i in idx]

    # ground: the slope line through the first slope marker (or from the slope angle)
    params = info.get("params", {})
    slope = float(params.get("slope", math.radians(-2.0)))
    first = next((f["slope"] for f in frames if f["slope"] is not None and len(f["slope"]) >= 2), None)
    if first is not None:
        p0 = first[0]
        u = (first[-1] - first[0]) / np.linalg.norm(first[-1] - first[0])
    else:
        p0, u = np.zeros(2), np.array([math.cos(slope), math.sin(slope)])

    def ground_z(x: np.ndarray | float) -> np.ndarray | float:
        return p0[1] + (np.asarray(x) - p0[0]) * u[1] / u[0]

    hips = np.array([[f["masses"][0][0], f["masses"][0][1]] if f["masses"] else [np.nan, np.nan] for f in picks])
    xs = np.concatenate([np.concatenate(f["legs"] + f["feet"])[:, 0] for f in picks if f["legs"]])
    x_lo, x_hi = float(np.nanmin(xs)) - 3.0, float(np.nanmax(xs)) + 3.0
    W, H = 2.4, 1.5

    fig = Figure(figsize=(6.4, 4.4), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.84))
    ax.set_aspect("equal")
    ax.set_axis_off()
    gx = np.array([x_lo, x_hi])
    ax.add_patch(Polygon([[x_lo, ground_z(x_lo)], [x_hi, ground_z(x_hi)], [x_hi, ground_z(x_hi) - 5],
                          [x_lo, ground_z(x_lo) - 5]], closed=True, fc="0.88", ec="none", zorder=0))
    ax.plot(gx, ground_z(gx), color=(0.3, 0.55, 0.3), lw=2.0, zorder=1)
    # tick marks every 0.2 m along the slope, so the ground is seen to move under the camera
    s_lo, s_hi = (x_lo - p0[0]) / u[0], (x_hi - p0[0]) / u[0]
    nrm = np.array([u[1], -u[0]]) if u[0] > 0 else np.array([-u[1], u[0]])   # pointing into the ground
    for s in np.arange(math.floor(s_lo / 0.2) * 0.2, s_hi, 0.2):
        a = p0 + s * u
        b = a + 0.05 * nrm
        ax.plot([a[0], b[0]], [a[1], b[1]], color="0.55", lw=0.8, zorder=1)
    trail, = ax.plot([], [], color="0.6", lw=0.8, ls=":", zorder=2)
    n_legs = max(len(f["legs"]) for f in picks)
    n_feet = max(len(f["feet"]) for f in picks)
    n_mass = max(len(f["masses"]) for f in picks)
    legs = [ax.add_line(Line2D([], [], lw=4.0, solid_capstyle="round", zorder=4)) for _ in range(n_legs)]
    feet = [ax.add_patch(Polygon(np.zeros((3, 2)), closed=True, lw=1.5, zorder=5)) for _ in range(n_feet)]
    masses = [ax.add_patch(Circle((0, 0), 0.01, zorder=6)) for _ in range(n_mass)]
    clock = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", ha="left", fontsize=9, family="monospace")
    flash = ax.text(0.99, 0.98, "", transform=ax.transAxes, va="top", ha="right", fontsize=10, color="C3",
                    fontweight="bold")
    title = "Passive biped on semielliptical feet"
    if params:
        title += (f"\nra = {params.get('ra', math.nan):.3g} m, rb = {params.get('rb', math.nan):.3g} m, "
                  f"slope {math.degrees(slope):.3g}°")
    fig.suptitle(title, fontsize=10, y=0.985)
    fig.legend(handles=[Line2D([], [], color=_LEFT_RGB, lw=4, label="left leg"),
                        Line2D([], [], color=_RIGHT_RGB, lw=4, label="right leg")],
               loc="lower center", fontsize=8, frameon=False, ncol=2, bbox_to_anchor=(0.5, 0.0))
    hs_times = [e["time"] for e in events if e["event"] == HEEL_STRIKE]
    to_events = [e for e in events if e["event"] == TOE_OFF]
    falls = [e["time"] for e in events if e["event"] == FALL]

    def draw(k: int):
        f = picks[k]
        for i, line in enumerate(legs):
            if i < len(f["legs"]):
                line.set_data(f["legs"][i][:, 0], f["legs"][i][:, 1])
                line.set_color(f["leg_colours"][i])
            else:
                line.set_data([], [])
        for i, patch in enumerate(feet):
            if i < len(f["feet"]):
                patch.set_xy(f["feet"][i])      # the half ellipse, closed by its flat top
                r, g, b = f["foot_colours"][i]
                patch.set_facecolor((r, g, b, 0.35))
                patch.set_edgecolor((r, g, b, 1.0))
                patch.set_visible(True)
            else:
                patch.set_visible(False)
        for i, c in enumerate(masses):
            if i < len(f["masses"]):
                x, z, rad, rgb = f["masses"][i]
                c.set_center((x, z))
                c.set_radius(max(rad, 0.012))
                c.set_facecolor(rgb)
                c.set_edgecolor("k")
                c.set_visible(True)
            else:
                c.set_visible(False)
        hx, hz = hips[k]
        if math.isfinite(hx):
            zg = float(ground_z(hx))
            ax.set_xlim(hx - 0.5 * W, hx + 0.5 * W)
            ax.set_ylim(zg - 0.2, zg - 0.2 + H)
        lo = max(0, k - int(2.0 * play_fps))
        trail.set_data(hips[lo:k + 1, 0], hips[lo:k + 1, 1])
        t = f["t"]
        step = sum(1 for e in to_events if e["time"] < t - 1e-9)
        clock.set_text(f"t = {t:6.3f} s   step {step + 1}")
        recent = [h for h in hs_times if 0 <= t - h < 0.2]
        fell = [x for x in falls if t >= x - 1e-9]
        flash.set_text("FALL" if fell else ("heel strike" if recent else ""))
        return []

    anim = manim.FuncAnimation(fig, draw, frames=len(picks), blit=False, repeat=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        writer = manim.PillowWriter(fps=play_fps)
    else:
        writer = manim.FFMpegWriter(fps=play_fps, bitrate=1800)
    anim.save(str(out), writer=writer, dpi=dpi)
    return out
