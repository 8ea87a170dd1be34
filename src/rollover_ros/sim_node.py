"""rollover_sim: the walker simulated by the core, published as ROS 2 topics.

Node `/rollover_sim` (the launcher's name; any name works). Topics (relative, so a namespace
moves them), all stamps simulated time:

  walker/joint_states   sensor_msgs/JointState   left_hip, right_hip: leg angle from the slope
                        normal [rad], > 0 when that leg's foot is ahead of the hip; left_leg,
                        right_leg: leg length [m] (MODEL.md option B: hip to foot bottom);
                        velocity [rad/s, m/s]; effort: 0 for the hips, spring-damper force along
                        the leg k (Lnat - L) - b L' [N] (> 0 pushes hip and foot apart).
  walker/grf/left       geometry_msgs/WrenchStamped  ground force on that foot [N], frame_id
  walker/grf/right      'slope': x along the ground in the walking direction, y normal to the
                        ground (up), z lateral (left); torque 0 (point contact); all zero while
                        the foot is in the air. 'world' = 'slope' rotated by the slope angle.
  walker/events         rollover_interfaces/GaitEvent  HEEL_STRIKE, TOE_OFF, FALL, RESET
  walker/energy         rollover_interfaces/WalkerEnergy
  walker/markers        visualization_msgs/MarkerArray in frame 'world' (x forward and
                        horizontal, z up; the walker in the x-z plane): rollover.walker_msgs's
                        drawing: legs (ns 'legs', LINE_LIST), feet ('feet', LINE_STRIP ellipses),
                        hip and foot masses ('masses', SPHERE), the slope ('slope'); left leg
                        blue, right orange; marker_rate_hz of simulated time.
  /clock                rosgraph_msgs/Clock, clock_rate_hz of simulated time.

Services: ~/reset (std_srvs/Trigger): restart from the initial state with the current
parameters; ~/pause (std_srvs/SetBool): true pauses, false resumes.

Parameters (validated in the set-parameters callback; a rejected change keeps the old value and
returns the reason): ra, rb [m]; hip_mass, foot_mass [kg], foot_mass_offset, natural_leg_length
[m], stiffness [N/m], damping [N s/m], gravity [m/s^2] (Table I defaults; the BipedParams names,
explicit values: 0 is 0 here, not "default"); slope_deg (-2); initial_state (8 numbers,
GaitResult convention; empty: the fixed point of the gait, found with the core); perturb (added
to theta, psi and their rates of that state, rad and rad/s; 0); rate_hz (1000: sample rate of
simulated time); real_time_factor (1.0 paces to the wall clock, 0 runs as fast as it can);
steps (0 = forever); marker_rate_hz (30, 0 = no markers); clock_rate_hz (100; at most rate_hz);
wait_for_subscribers (0; N: hold at t = 0 until walker/joint_states has N matched subscriptions
and no topic of the node has gained one for 0.3 s, so that a subscriber's other topics are
matched too); ack_timeout_s (1.0, see below). Changing a model parameter (foot, biped, slope,
initial state, perturb, rate) restarts the walk, as ~/reset does; the others apply at once.

Delivery: joint_states, grf, energy are RELIABLE / KEEP_LAST(1000). Before publishing more, the
node makes sure that no subscriber has more than 1000 samples unacknowledged (it waits up to
ack_timeout_s for their acknowledgements when it would), so the history still holds every sample
a reliable subscriber has not confirmed: a subscriber that keeps up with its reads (KEEP_ALL, or
a deep enough KEEP_LAST) receives every message, at any real_time_factor. A subscriber that
stops reading slows the node to 1000 samples per ack_timeout_s, and then loses samples. markers
and /clock (depth 1000) and events (depth 100) are flow-controlled the same way, each against its
own depth, so their few messages do not hold the walk back. This relies on Fast DDS's
asynchronous publication mode, which main() selects (RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS
unless set): measured with SYNCHRONOUS, the node ran at 1x instead of 15x and lost a message.
Samples are packed into CDR bytes in batches (rawmsg.RawLayout) from the core's message layouts
(rollover.walker_msgs) and published raw: rosidl message objects cost ~25 us each.

A fall publishes a FALL event (with the reason in its message) and stops publishing; the node
stays up and ~/reset starts again. After `steps` steps it stops likewise (no event).
"""
from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray
from rollover_interfaces.msg import GaitEvent, WalkerEnergy

from rollover.errors import ParameterError
from rollover.params import NOMINAL, Params

from . import _node
from .convert import state_vector
from .rawmsg import RawLayout, msg_from_dict, split_ns, stamp_slots
from rollover import walker_msgs as wm
from rollover.step import positions
from rollover.simulate import LEFT, RIGHT

from .walker import EV_RESET, Chunk, Episode, marker_points

BATCH = 250            # samples per publish batch (then wait for acknowledgements)
DEPTH = 1000           # history depth of the data topics, markers and /clock (>= BATCH)
EVENT_DEPTH = 100      # history depth of walker/events
TICK_PACED_S = 0.005   # timer period when paced to the wall clock
TICK_FAST_S = 0.001    # timer period at real_time_factor 0
TICK_IDLE_S = 0.05     # timer period while paused, fallen, done or idle
TICK_HELD_S = 0.01     # timer period while waiting for subscribers
SLICE_S = 0.05         # wall time one timer callback may publish for before yielding
MAX_LAG_S = 0.5        # s of simulated time behind the wall clock after which pacing re-anchors
SETTLE_S = 0.3         # wait_for_subscribers: s without new subscriptions before starting

MODEL_PARAMS = ("ra", "rb", "hip_mass", "foot_mass", "foot_mass_offset", "stiffness", "damping",
                "natural_leg_length", "gravity", "slope_deg", "initial_state", "perturb", "rate_hz")
DEFAULTS: dict[str, Any] = {
    "ra": NOMINAL.ra, "rb": NOMINAL.rb,
    "hip_mass": NOMINAL.M, "foot_mass": NOMINAL.m, "foot_mass_offset": NOMINAL.l,
    "stiffness": NOMINAL.k, "damping": NOMINAL.b, "natural_leg_length": NOMINAL.Lnat,
    "gravity": NOMINAL.g, "slope_deg": -2.0,
    "initial_state": [], "perturb": 0.0,
    "rate_hz": 1000.0, "real_time_factor": 1.0, "steps": 0,
    "marker_rate_hz": 30.0, "clock_rate_hz": 100.0,
    "wait_for_subscribers": 0, "ack_timeout_s": 1.0,
}
_BIPED = {"hip_mass": "M", "foot_mass": "m", "foot_mass_offset": "l", "stiffness": "k",
          "damping": "b", "natural_leg_length": "Lnat", "gravity": "g"}
_DESCRIPTIONS = {
    "ra": "foot semi-axis across the leg, m", "rb": "foot semi-axis along the leg, m",
    "hip_mass": "hip mass M, kg", "foot_mass": "foot mass m (each leg), kg",
    "foot_mass_offset": "height l of the foot mass above the foot bottom, m",
    "stiffness": "leg spring k, N/m", "damping": "leg damper b, N s/m",
    "natural_leg_length": "natural leg length Lnat, m", "gravity": "g, m/s^2",
    "slope_deg": "slope, degrees (negative = downhill)",
    "initial_state": "8 numbers theta psi L1 L2 and rates (rad, m, rad/s, m/s); empty = the gait's fixed point",
    "perturb": "added to theta, psi, theta', psi' of the initial state (rad, rad/s)",
    "rate_hz": "samples per simulated second", "real_time_factor": "1 = wall clock, 0 = as fast as possible",
    "steps": "steps to walk, 0 = forever", "marker_rate_hz": "markers per simulated second, 0 = none",
    "clock_rate_hz": "/clock messages per simulated second (at most rate_hz)",
    "wait_for_subscribers": "hold at t = 0 until walker/joint_states has this many subscribers",
    "ack_timeout_s": "longest wait for subscribers to acknowledge a batch, s",
}


def _num(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(f"{name} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {v}")
    return v


def _int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ParameterError(f"{name} must be an integer, got {v!r}")
    return int(v)


def validate(values: dict[str, Any]) -> dict[str, Any]:
    """Check a full set of parameter values; returns them normalised with 'params' (Params) and
    'x0' (None or an 8-vector) added. Raises ParameterError naming the bad value."""
    v = dict(values)
    for name in ("ra", "rb", "slope_deg", "perturb", *_BIPED):
        v[name] = _num(name, v[name])
    p = Params(ra=v["ra"], rb=v["rb"], slope=math.radians(v["slope_deg"]),
               **{attr: v[name] for name, attr in _BIPED.items()})
    init = v["initial_state"]
    if isinstance(init, (str, bytes)) or not hasattr(init, "__len__"):
        raise ParameterError(f"initial_state must be a list of 8 numbers or empty, got {init!r}")
    init = list(init)
    x0 = None
    if len(init):
        if any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in init):
            raise ParameterError(f"initial_state must be numbers, got {init!r}")
        x0 = state_vector(init, "initial_state")
    rate = _num("rate_hz", v["rate_hz"])
    if not 1.0 <= rate <= 1e5:
        raise ParameterError(f"rate_hz must be in [1, 1e5], got {rate}")
    rtf = _num("real_time_factor", v["real_time_factor"])
    if not 0.0 <= rtf <= 1e6:
        raise ParameterError(f"real_time_factor must be in [0, 1e6] (0 = as fast as possible), got {rtf}")
    steps = _int("steps", v["steps"])
    if steps < 0:
        raise ParameterError(f"steps must be >= 0 (0 = forever), got {steps}")
    mr = _num("marker_rate_hz", v["marker_rate_hz"])
    if not 0.0 <= mr <= 1000.0:
        raise ParameterError(f"marker_rate_hz must be in [0, 1000] (0 = off), got {mr}")
    cr = _num("clock_rate_hz", v["clock_rate_hz"])
    if not 0.0 < cr <= 1e5:
        raise ParameterError(f"clock_rate_hz must be in (0, 1e5], got {cr}")
    wfs = _int("wait_for_subscribers", v["wait_for_subscribers"])
    if not 0 <= wfs <= 1000:
        raise ParameterError(f"wait_for_subscribers must be in [0, 1000], got {wfs}")
    ack = _num("ack_timeout_s", v["ack_timeout_s"])
    if not 0.0 <= ack <= 60.0:
        raise ParameterError(f"ack_timeout_s must be in [0, 60], got {ack}")
    v.update(rate_hz=rate, real_time_factor=rtf, steps=steps, marker_rate_hz=mr, clock_rate_hz=cr,
             wait_for_subscribers=wfs, ack_timeout_s=ack, initial_state=init, params=p, x0=x0)
    return v


def _qos(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _vec_setter(*paths):
    def setter(m: Any, vals: Any) -> None:
        for (obj, attr), val in zip(((p(m), a) for p, a in paths), vals):
            setattr(obj, attr, float(val))
    return setter


def _points_setter(marker_index: int, npts: int):
    from geometry_msgs.msg import Point

    def setter(m: Any, vals: Any) -> None:
        vals = [float(a) for a in vals]
        m.markers[marker_index].points = [Point(x=vals[3 * i], y=vals[3 * i + 1], z=vals[3 * i + 2])
                                          for i in range(npts)]
    return setter


def _pose_setter(marker_index: int):
    def setter(m: Any, vals: Any) -> None:
        pos = m.markers[marker_index].pose.position
        pos.x, pos.y, pos.z = (float(a) for a in vals)
    return setter


def _layouts() -> dict[str, Any]:
    """RawLayouts of the high-rate messages, built from the core's message dicts
    (rollover.walker_msgs), so the node publishes what `rollover simulate --out BAG` records."""
    js = msg_from_dict(JointState, {"header": {"frame_id": ""}, "name": list(wm.JOINT_NAMES)})

    def arr(field):
        return lambda m, v: setattr(m, field, [float(a) for a in v])
    L: dict[str, Any] = {"js": RawLayout(js, {**stamp_slots(lambda m: m.header.stamp),
                                              "position": ("f8", 4, arr("position")),
                                              "velocity": ("f8", 4, arr("velocity")),
                                              "effort": ("f8", 4, arr("effort"))})}
    w = msg_from_dict(WrenchStamped, wm.wrench(0.0, np.zeros(2)))
    wr = lambda m: m.wrench  # noqa: E731
    L["wrench"] = RawLayout(w, {**stamp_slots(lambda m: m.header.stamp), "wrench": ("f8", 6, _vec_setter(
        (lambda m: wr(m).force, "x"), (lambda m: wr(m).force, "y"), (lambda m: wr(m).force, "z"),
        (lambda m: wr(m).torque, "x"), (lambda m: wr(m).torque, "y"), (lambda m: wr(m).torque, "z")))})
    e = msg_from_dict(WalkerEnergy, wm.energy(0.0, 0.0, 0.0, 0.0, 0.0))
    L["energy"] = RawLayout(e, {**stamp_slots(lambda m: m.header.stamp), "energy": ("f8", 5, _vec_setter(
        *((lambda m: m, a) for a in ("kinetic", "elastic", "gravitational", "dissipated", "total"))))})
    L["clock"] = RawLayout(Clock(), stamp_slots(lambda m: m.clock))
    L["markers"] = {leg: _marker_layout(leg) for leg in (LEFT, RIGHT)}
    return L


def _marker_layout(stance: int) -> tuple[RawLayout, list[tuple[str, str]]]:
    """The MarkerArray of walker_msgs.markers for a stance leg (colours follow the legs), with a
    slot per marker for its stamp and its points (lines) or position (spheres)."""
    from rollover.gait import nominal_gait
    g = nominal_gait()
    proto_dict = wm.markers(0.0, g.params, g.fixed_point, 0.0, stance)
    ma = msg_from_dict(MarkerArray, proto_dict)
    slots: dict[str, Any] = {}
    names: list[tuple[str, str]] = []     # (slot name, key of walker.marker_points)
    for i, md in enumerate(proto_dict["markers"]):
        key = f"{md['ns']}_{md['id']}"
        slots.update(stamp_slots(lambda mm, i=i: mm.markers[i].header.stamp, prefix=f"m{i}_"))
        if md["points"]:
            slots[f"m{i}_xyz"] = ("f8", 3 * len(md["points"]), _points_setter(i, len(md["points"])))
        else:
            slots[f"m{i}_xyz"] = ("f8", 3, _pose_setter(i))
        names.append((f"m{i}_xyz", key))
    return RawLayout(ma, slots), names


def _raw_publish(pub):
    """The publisher's C publish_raw (skips rclpy's per-call wrapper, ~4 us of 10) or publish."""
    inner = getattr(pub, "_Publisher__publisher", None)
    fn = getattr(inner, "publish_raw", None)
    return fn if fn is not None else pub.publish


class SimNode(Node):
    def __init__(self, node_name: str = "rollover_sim", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        dyn = {name: ParameterDescriptor(description=_DESCRIPTIONS.get(name, ""), dynamic_typing=True)
               for name in DEFAULTS}
        for name, default in DEFAULTS.items():
            self.declare_parameter(name, default, dyn[name])
        self.cfg = validate({n: self.get_parameter(n).value for n in DEFAULTS})   # ParameterError: exit 2
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.layouts = _layouts()
        q = _qos(DEPTH)
        self.pub_js = self.create_publisher(JointState, "walker/joint_states", q)
        self.pub_left = self.create_publisher(WrenchStamped, "walker/grf/left", q)
        self.pub_right = self.create_publisher(WrenchStamped, "walker/grf/right", q)
        self.pub_energy = self.create_publisher(WalkerEnergy, "walker/energy", q)
        self.pub_events = self.create_publisher(GaitEvent, "walker/events", _qos(EVENT_DEPTH))
        self.pub_markers = self.create_publisher(MarkerArray, "walker/markers", q)
        self.pub_clock = self.create_publisher(Clock, "/clock", q)
        self._data_pubs = [self.pub_js, self.pub_left, self.pub_right, self.pub_energy]
        # flow control: per publisher, [messages not yet acknowledged by every subscriber, depth]
        self._window = {pub: [0, DEPTH] for pub in (*self._data_pubs, self.pub_markers, self.pub_clock)}
        self._window[self.pub_events] = [0, EVENT_DEPTH]
        self._raw = [_raw_publish(p) for p in self._data_pubs]
        self._raw_clock = _raw_publish(self.pub_clock)
        self._raw_markers = _raw_publish(self.pub_markers)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)

        self.state = "idle"          # running | paused-by-user is a flag | fallen | done | idle
        self.paused = False
        self.episode: Episode | None = None
        self.chunk: Chunk | None = None
        self.cursor = 0
        self.pending_events: list = []
        self.t_base = 0.0            # ROS time (s) of the current episode's t = 0
        self.last_stamp = -math.inf  # last published sample stamp (ROS time, s)
        self.next_clock = 0.0
        self.next_marker = 0.0
        self.held = False
        self.anchor: tuple[float, float] | None = None   # (wall monotonic, sim ROS time)
        self.reset_requested = False
        self.published_samples = 0
        self._warned_ack = 0.0
        self._timer = None
        ok, msg = self.reset()
        if ok:
            self.get_logger().info(f"{msg}, {self.cfg['rate_hz']:g} samples/s at real_time_factor "
                                   f"{self.cfg['real_time_factor']:g}")
        else:
            self.get_logger().error(msg)
        self._set_timer()

    # --- parameters ----------------------------------------------------------------------

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = {n: self.get_parameter(n).value for n in DEFAULTS}
        for prm in params:
            if prm.name not in DEFAULTS:
                return SetParametersResult(successful=False, reason=f"unknown parameter {prm.name}")
            values[prm.name] = prm.value
        try:
            new = validate(values)
        except (ParameterError, ValueError) as e:
            return SetParametersResult(successful=False, reason=str(e))
        old = self.cfg
        self.cfg = new
        if any(p.name in MODEL_PARAMS for p in params):
            self.reset_requested = True
            if self.state != "running":
                self.state = "running"   # the tick performs the reset
        if new["real_time_factor"] != old["real_time_factor"]:
            self.anchor = None
        self._set_timer()
        return SetParametersResult(successful=True)

    def _set_timer(self) -> None:
        if not self.context.ok():
            return
        if self.state != "running" or self.paused:
            period = TICK_IDLE_S
        elif self.held:
            period = TICK_HELD_S
        else:
            period = TICK_FAST_S if self.cfg["real_time_factor"] == 0 else TICK_PACED_S
        if self._timer is not None:
            if abs(self._timer.timer_period_ns - period * 1e9) < 1:
                return
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(period, self._tick)

    # --- services ------------------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        ok, msg = self.reset()
        self._set_timer()
        response.success, response.message = ok, msg
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.paused = bool(request.data)
        self.anchor = None
        self._set_timer()
        response.success = True
        response.message = f"{'paused' if self.paused else 'running'} ({self.state})"
        return response

    # --- episodes ------------------------------------------------------------------------

    def reset(self) -> tuple[bool, str]:
        """Start a new episode from the configured initial state. (ok, message)."""
        self.reset_requested = False
        cfg = self.cfg
        p: Params = cfg["params"]
        x0 = cfg["x0"]
        if x0 is None:
            from rollover.gait import find_gait
            g = find_gait(p)
            if not g.found:
                self.state, self.episode, self.chunk = "idle", None, None
                return False, (f"no gait to start from for ra={p.ra}, rb={p.rb}, slope {p.slope_deg:.4g} deg: "
                               f"{g.message}; set initial_state")
            x0 = g.fixed_point.copy()
        x0 = np.asarray(x0, dtype=float) + cfg["perturb"] * np.array([1, 1, 0, 0, 1, 1, 0, 0], dtype=float)
        self.episode = Episode(p, x0, cfg["rate_hz"])
        self.chunk, self.cursor = None, 0
        if math.isfinite(self.last_stamp):
            self.t_base = self.last_stamp + 1.0 / cfg["rate_hz"]
        hip0 = float(positions(p, x0)["hip"][0])
        self.pending_events = [(0.0, EV_RESET, 0, 0, x0.copy(), "reset", 0.0, hip0, 0.0)]
        self.next_clock = self.t_base
        self.next_marker = self.t_base
        self.anchor = None
        self.held = cfg["wait_for_subscribers"] > 0
        self._held_counts = None
        self.state = "running"
        return True, (f"walking from {'the fixed point' if cfg['x0'] is None else 'initial_state'} "
                      f"(ra={p.ra}, rb={p.rb}, slope {p.slope_deg:.4g} deg)")

    def _next_chunk(self) -> bool:
        ep = self.episode
        if ep is None or ep.ended:
            return False
        steps = self.cfg["steps"]
        if steps and ep.k >= steps:
            self.state = "done"
            self.get_logger().info(f"walked {ep.k} steps ({self.last_stamp - self.t_base:.3f} s simulated)")
            return False
        self.chunk = ep.next_step()
        self.cursor = 0
        for ev in self.chunk.events:
            self.pending_events.append((ev.time, ev.kind, ev.foot, ev.step, ev.state, ev.message,
                                        ev.dissipated, ev.hip_x, ev.impact_loss))
        return True

    # --- publishing ----------------------------------------------------------------------

    def _tick(self) -> None:
        if not self.context.ok():      # shutting down (SIGINT/SIGTERM): publish nothing more
            return
        try:
            self._tick_inner()
        except Exception as e:  # noqa: BLE001 - keep the node alive, report, stop walking
            if not self.context.ok():
                return
            self.get_logger().error(f"simulation stopped: {type(e).__name__}: {e}")
            self.state = "idle"
        self._set_timer()

    def _tick_inner(self) -> None:
        if self.reset_requested:
            ok, msg = self.reset()
            (self.get_logger().info if ok else self.get_logger().error)(msg)
        if self.state != "running" or self.paused:
            return
        if self.held:
            # joint_states has N subscribers, and no topic has gained one for SETTLE_S (so the
            # other subscriptions of the same subscribers are matched as well)
            if self.pub_js.get_subscription_count() < self.cfg["wait_for_subscribers"]:
                self._held_counts = None
                return
            counts = tuple(p.get_subscription_count() for p in (*self._data_pubs, self.pub_events,
                                                                self.pub_markers, self.pub_clock))
            now = time.monotonic()
            if self._held_counts is None or counts != self._held_counts[0]:
                self._held_counts = (counts, now)
                return
            if now - self._held_counts[1] < SETTLE_S:
                return
            self.held = False
        rtf = self.cfg["real_time_factor"]
        start = time.monotonic()
        if rtf > 0:
            now = time.monotonic()
            sim_now = self.last_stamp if math.isfinite(self.last_stamp) else self.t_base
            if self.anchor is None or (now - self.anchor[0]) * rtf + self.anchor[1] - sim_now > MAX_LAG_S:
                self.anchor = (now, sim_now)
            limit = self.anchor[1] + (now - self.anchor[0]) * rtf
        else:
            limit = math.inf
        while time.monotonic() - start < SLICE_S:
            if self.chunk is None or self.cursor >= self.chunk.n:
                if not self._flush_events(limit):
                    return
                if self.chunk is not None and self.chunk.status != 0:
                    self._fallen()
                    return
                if not self._next_chunk():
                    return
                continue
            c = self.chunk
            stamps = c.t[self.cursor:] + self.t_base
            n = min(BATCH, int(np.searchsorted(stamps, limit, side="right")))
            if n <= 0:
                self._flush_events(limit)
                return
            self._publish(c, self.cursor, self.cursor + n)
            self.cursor += n

    def _flush_events(self, limit: float) -> bool:
        """Publish pending events up to ROS time `limit`; False if some wait for later."""
        while self.pending_events:
            t, kind, foot, step, state, message, *energy = self.pending_events[0]
            if t + self.t_base > limit:
                return False
            self.pending_events.pop(0)
            self._publish_event(t, kind, foot, step, state, message, *energy)
        return True

    def _publish_event(self, t: float, kind: int, foot: int, step: int, state: np.ndarray, message: str,
                       dissipated: float = math.nan, hip_x: float = math.nan, impact_loss: float = 0.0) -> None:
        self._make_room(self.pub_events, 1)
        ev = GaitEvent()
        sec, nsec = divmod(int(round((t + self.t_base) * 1e9)), 1_000_000_000)
        ev.header.stamp.sec, ev.header.stamp.nanosec = int(sec), int(nsec)
        ev.event, ev.foot, ev.step_index, ev.time = int(kind), int(foot), int(step), float(t)
        ev.state = np.array([float(a) for a in state], dtype=float)
        ev.dissipated, ev.hip_x, ev.impact_loss = float(dissipated), float(hip_x), float(impact_loss)
        ev.message = str(message)
        self.pub_events.publish(ev)
        self._window[self.pub_events][0] += 1

    def _fallen(self) -> None:
        c = self.chunk
        self.state = "fallen"
        self.get_logger().warning(f"the walker fell at t = {self.last_stamp - self.t_base:.3f} s "
                                  f"(step {c.step}): {c.message}; call ~/reset to start again")

    def _publish(self, c: Chunk, i0: int, i1: int) -> None:
        n = i1 - i0
        stamps = c.t[i0:i1] + self.t_base
        sec, nsec = split_ns(stamps)
        L = self.layouts
        zeros = np.zeros((n, 1))
        js = L["js"].pack(n, sec=sec, nanosec=nsec, position=c.position[i0:i1], velocity=c.velocity[i0:i1],
                          effort=c.effort[i0:i1])
        gl = L["wrench"].pack(n, sec=sec, nanosec=nsec,
                              wrench=np.hstack([c.grf_left[i0:i1], zeros, zeros, zeros, zeros]))
        gr = L["wrench"].pack(n, sec=sec, nanosec=nsec,
                              wrench=np.hstack([c.grf_right[i0:i1], zeros, zeros, zeros, zeros]))
        en = L["energy"].pack(n, sec=sec, nanosec=nsec, energy=c.energy[i0:i1])
        # interleave events, /clock and markers in time order (/clock before the data it stamps)
        cr = min(self.cfg["clock_rate_hz"], self.cfg["rate_hz"])
        mr = self.cfg["marker_rate_hz"]
        clock_at, marker_at = [], []
        for j in range(n):
            s = stamps[j]
            if s >= self.next_clock - 1e-9:
                clock_at.append(j)
                self.next_clock += 1.0 / cr
                if self.next_clock <= s:
                    self.next_clock = s + 1.0 / cr
            if mr > 0 and s >= self.next_marker - 1e-9:
                marker_at.append(j)
                self.next_marker += 1.0 / mr
                if self.next_marker <= s:
                    self.next_marker = s + 1.0 / mr
        for pub in self._data_pubs:
            self._make_room(pub, n)
        self._make_room(self.pub_clock, len(clock_at))
        self._make_room(self.pub_markers, len(marker_at))
        clocks = dict(zip(clock_at, L["clock"].pack(len(clock_at), sec=sec[clock_at], nanosec=nsec[clock_at])))
        markers = dict(zip(marker_at, self._marker_bytes(c, [i0 + j for j in marker_at], sec[marker_at],
                                                         nsec[marker_at]))) if marker_at else {}
        pj, pl, pr, pe = self._raw
        for j in range(n):
            if self.pending_events and self.pending_events[0][0] + self.t_base <= stamps[j]:
                self._flush_events(stamps[j])
            b = clocks.get(j)
            if b is not None:
                self._raw_clock(b)
            pj(js[j])
            pl(gl[j])
            pr(gr[j])
            pe(en[j])
            b = markers.get(j)
            if b is not None:
                self._raw_markers(b)
        self.last_stamp = float(stamps[-1])
        self.published_samples += n
        for pub in self._data_pubs:
            self._window[pub][0] += n
        self._window[self.pub_clock][0] += len(clock_at)
        self._window[self.pub_markers][0] += len(marker_at)
        zero = Duration(nanoseconds=0)
        for pub, w in self._window.items():
            if w[0] and pub.wait_for_all_acked(zero):
                w[0] = 0

    def _make_room(self, pub, n: int) -> None:
        """Flow control: never more messages unacknowledged by some subscriber than the history
        depth, so the KEEP_LAST history still holds every message a reliable reader has not
        confirmed. Waits up to ack_timeout_s, then goes on (that reader may lose messages)."""
        w = self._window[pub]
        if w[0] + n <= w[1]:
            return
        timeout = self.cfg["ack_timeout_s"]
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9))):
            now = time.monotonic()
            if now - self._warned_ack > 10.0:
                self._warned_ack = now
                self.get_logger().warning(f"a subscriber of {pub.topic_name} did not acknowledge {w[0]} messages "
                                          f"within {timeout} s; going on (it may lose messages)")
        w[0] = 0

    def _marker_bytes(self, c: Chunk, idx: list[int], sec: np.ndarray, nsec: np.ndarray) -> list[bytes]:
        layout, names = self.layouts["markers"][c.stance]
        pts = marker_points(self.episode.params, c.x[idx], c.x0)
        k = len(idx)
        vals: dict[str, Any] = {}
        for i, (slot, key) in enumerate(names):
            vals[f"m{i}_sec"], vals[f"m{i}_nanosec"] = sec, nsec
            vals[slot] = pts[key].reshape(k, -1)
        return layout.pack(k, **vals)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rollover-sim", description="The walker simulated by the core, on ROS 2 topics.")
    p.add_argument("--name", default="rollover_sim", help="node name (rollover_sim)")
    return p


def main(argv: list[str] | None = None) -> int:
    return _node.run("rollover-sim", lambda a: SimNode(a.name), build_parser(), argv,
                     env_defaults={"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"})


if __name__ == "__main__":
    raise SystemExit(main())
