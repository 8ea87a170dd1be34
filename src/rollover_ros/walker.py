"""The simulator's episode: the core's simulation one step at a time, mapped to what the ROS
simulator publishes (no ROS here, no physics either: every number comes from rollover.simulate,
rollover.energy, rollover.step and rollover.foot).

Time: an episode starts at t = 0 (its RESET); samples lie on the core's sampling grid of
1/rate_hz, which restarts at every step start, so the interval across a toe-off is between 0.5
and 1.5 sample periods (the core's event samples at heel strike and toe-off are not published as
samples; they are the GaitEvents). Frames: the slope frame of MODEL.md sec. 1 (x along the ground
in the walking direction, y normal to it, z = x cross y, lateral to the left); 'world' is the
slope frame rotated by the slope angle a, drawn in the world x-z plane with z up
(X = x cos a - y sin a, Z = x sin a + y cos a), so the walker visibly walks downhill in +X.
The message layouts and the drawing are those of rollover.walker_msgs (what `rollover simulate
--out BAG` records); this module computes the same numbers for whole steps at once. Energies
follow WalkerEnergy.msg: gravitational relative to the episode's start.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from rollover import foot as footmod
from rollover.energy import energies
from rollover.errors import Status
from rollover.params import Params
from rollover.simulate import LEFT, RIGHT, simulate
from rollover.step import contact_advance, positions

EV_HEEL_STRIKE, EV_TOE_OFF, EV_FALL, EV_RESET = 0, 1, 2, 3   # GaitEvent constants
_KINDS = {"heel_strike": EV_HEEL_STRIKE, "toe_off": EV_TOE_OFF, "fall": EV_FALL}
_GRID_TOL = 1e-6   # |t rate - round(t rate)| below this: a grid sample, not an event sample


@dataclasses.dataclass
class Event:
    time: float            # s since the episode's reset
    kind: int              # EV_*
    foot: int              # LEFT / RIGHT (GaitEvent FOOT_LEFT / FOOT_RIGHT)
    step: int
    state: np.ndarray      # (8) model state at the event
    message: str = ""
    dissipated: float = math.nan   # J since the reset (GaitEvent.dissipated)
    hip_x: float = math.nan        # m along the slope from the reset's contact reference
    impact_loss: float = 0.0       # J lost in this heel strike


@dataclasses.dataclass
class Chunk:
    """The published samples of one step (arrays of n) and its events."""
    step: int
    stance: int                 # LEFT/RIGHT: the physical leg that is the model's stance leg
    t: np.ndarray               # (n,) s since reset
    x: np.ndarray               # (n, 8) model state
    x0: float                   # stance contact reference along the slope, m
    position: np.ndarray        # (n, 4) left_hip, right_hip [rad], left_leg, right_leg [m]
    velocity: np.ndarray        # (n, 4) rad/s, m/s
    effort: np.ndarray          # (n, 4) 0, 0, leg forces [N] (compression > 0)
    grf_left: np.ndarray        # (n, 2) slope frame (x, y = normal), N
    grf_right: np.ndarray
    energy: np.ndarray          # (n, 5) kinetic, elastic, gravitational, dissipated, total, J
    events: list[Event]
    status: Status
    message: str

    @property
    def n(self) -> int:
        return len(self.t)


class Episode:
    """Walk from x0, one step per `next_step()`, forever or until a fall."""

    def __init__(self, params: Params, x0: np.ndarray, rate_hz: float) -> None:
        self.params = params
        self.rate_hz = float(rate_hz)
        self.x = np.asarray(x0, dtype=float).copy()
        self.x_start = self.x.copy()
        self.k = 0                 # steps completed
        self.t_off = 0.0           # s, start time of the current step
        self.xref = 0.0            # m, stance contact reference along the slope
        self.dissipated = 0.0      # J, damper + impact losses of completed steps
        self.vg0 = float(energies(params, self.x[None, :], 0.0)["gravitational"][0])
        self.last_t = -math.inf
        self.ended = False

    def next_step(self) -> Chunk:
        p = self.params
        tr = simulate(p, self.x, 1, self.rate_hz)
        stance = LEFT if self.k % 2 == 0 else RIGHT
        t_loc = tr.t
        # keep grid samples, strictly later than the last one published (0.5 period apart)
        frac = np.abs(t_loc * self.rate_hz - np.round(t_loc * self.rate_hz))
        keep = frac < _GRID_TOL
        t_all = t_loc + self.t_off
        min_gap = 0.5 / self.rate_hz
        last = self.last_t
        idx = []
        for i in np.flatnonzero(keep):
            if t_all[i] > last + min_gap:
                idx.append(i)
                last = t_all[i]
        idx = np.asarray(idx, dtype=int)
        if idx.size:
            self.last_t = float(t_all[idx[-1]])
        phys = tr.physical()
        if stance == RIGHT:   # simulate() calls the stance leg of its step 0 "left"
            phys = _swap_legs(phys)
        pos = np.column_stack([phys["left_angle"], phys["right_angle"], phys["left_length"], phys["right_length"]])
        vel = np.column_stack([phys["left_rate"], phys["right_rate"], phys["left_length_rate"], phys["right_length_rate"]])
        eff = np.zeros_like(pos)
        eff[:, 2] = leg_force(p, pos[:, 2], vel[:, 2])
        eff[:, 3] = leg_force(p, pos[:, 3], vel[:, 3])
        x = tr.x[idx]
        e = energies(p, x, self.xref) if len(idx) else {"kinetic": np.zeros(0), "elastic": np.zeros(0),
                                                        "gravitational": np.zeros(0)}
        grav = e["gravitational"] - self.vg0
        diss = tr.dissipated[idx] + self.dissipated
        energy = np.column_stack([e["kinetic"], e["elastic"], grav, diss,
                                  e["kinetic"] + e["elastic"] + grav + diss]) if len(idx) else np.zeros((0, 5))
        events = []
        for ev in tr.events:
            f = ev.foot if stance == LEFT else (RIGHT if ev.foot == LEFT else LEFT)
            events.append(Event(time=float(ev.time + self.t_off), kind=_KINDS[ev.kind], foot=int(f),
                                step=self.k, state=np.asarray(ev.state, dtype=float).copy(), message=ev.message,
                                dissipated=float(ev.dissipated + self.dissipated), hip_x=float(ev.hip_x + self.xref),
                                impact_loss=float(ev.impact_loss)))
        chunk = Chunk(step=self.k, stance=stance, t=t_all[idx], x=x, x0=self.xref,
                      position=pos[idx], velocity=vel[idx], effort=eff[idx],
                      grf_left=phys["grf_left"][idx], grf_right=phys["grf_right"][idx], energy=energy,
                      events=events, status=tr.status, message=tr.message)
        s = tr.steps[0]
        if tr.status != Status.OK:
            self.ended = True
            return chunk
        self.xref += contact_advance(p, s.x_hs_minus)
        self.dissipated += s.damper_loss + s.impact_loss
        self.t_off += s.t_to
        self.x = s.x_next.copy()
        self.k += 1
        return chunk


def _swap_legs(phys: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {}
    for key, v in phys.items():
        if key.startswith("left_"):
            out["right_" + key[5:]] = v
        elif key.startswith("right_"):
            out["left_" + key[6:]] = v
        elif key == "grf_left":
            out["grf_right"] = v
        elif key == "grf_right":
            out["grf_left"] = v
        else:
            out[key] = v
    return out


def leg_force(p: Params, L: np.ndarray, Ld: np.ndarray) -> np.ndarray:
    """Spring-damper force along a leg, N, > 0 pushing the hip away from the foot:
    k (Lnat - L) - b L' (MODEL.md sec. 4: K(q) and the Rayleigh term)."""
    return p.k * (p.Lnat - np.asarray(L)) - p.b * np.asarray(Ld)


# --- drawing -----------------------------------------------------------------------------------
# The markers are rollover.walker_msgs.markers (the core's drawing, shared with `rollover simulate
# --out BAG`), computed here for many states at once: the same points, vectorised.

FOOT_POINTS = 64      # rollover.foot.outline's default, as walker_msgs draws the feet
SLOPE_HALF = 3.0      # m of slope drawn on each side of the stance contact reference


def _ellipse(ra: float, rb: float, theta: np.ndarray, centre: np.ndarray, n: int) -> np.ndarray:
    """Lower half-ellipse outlines (k, 2, n) of feet at leg angles theta (k,) centred at (2, k)
    (rollover.foot.outline, vectorised over states)."""
    phi = np.linspace(-np.pi, 0.0, n)
    c, s_ = np.cos(theta)[:, None], np.sin(theta)[:, None]
    u, v = ra * np.cos(phi)[None, :], rb * np.sin(phi)[None, :]
    x = u * c + v * s_ + centre[0][:, None]
    y = -u * s_ + v * c + centre[1][:, None]
    return np.stack([x, y], axis=1)


def _world(p: Params, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slope-frame coordinates (any shape) -> world points (..., 3) in the x-z plane."""
    ca, sa = math.cos(p.slope), math.sin(p.slope)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return np.stack([x * ca - y * sa, np.zeros_like(x), x * sa + y * ca], axis=-1)


def marker_points(p: Params, x: np.ndarray, x0: float) -> dict[str, np.ndarray]:
    """The points of walker_msgs.markers for states x (k, 8) with contact reference x0, world
    frame: legs_0 [C1, H] and legs_1 [H, C2] (k,2,3), feet_0, feet_1 (k,FOOT_POINTS,3),
    masses_0..2 (hip, stance and swing foot mass; k,3), slope_0 (k,2,3)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    k = len(x)
    pos = positions(p, x, x0)                          # (2, k) each
    th, ps = x[:, 0], x[:, 1]
    c1 = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (k,)) for v in footmod.centre(p.ra, p.rb, th, x0)])
    H, P1, C2, P2 = (np.asarray(pos[n], dtype=float) for n in ("hip", "m1", "c2", "m2"))
    f1 = _ellipse(p.ra, p.rb, th, c1, FOOT_POINTS)
    f2 = _ellipse(p.ra, p.rb, -ps, C2, FOOT_POINTS)
    Hw, C1w, C2w = _world(p, H[0], H[1]), _world(p, c1[0], c1[1]), _world(p, C2[0], C2[1])
    return {
        "legs_0": np.stack([C1w, Hw], axis=1), "legs_1": np.stack([Hw, C2w], axis=1),
        "feet_0": _world(p, f1[:, 0], f1[:, 1]), "feet_1": _world(p, f2[:, 0], f2[:, 1]),
        "masses_0": Hw, "masses_1": _world(p, P1[0], P1[1]), "masses_2": _world(p, P2[0], P2[1]),
        "slope_0": np.broadcast_to(_world(p, np.array([x0 - SLOPE_HALF, x0 + SLOPE_HALF]), np.zeros(2)),
                                   (k, 2, 3)),
    }
