"""Multi-step simulation: the walker's time series (q, q', ground forces, energies, events).

`simulate(params, x0, steps)` chains step maps, sampling each at `rate_hz` of simulated time, and
maps the model's stance/swing legs onto the physical left/right legs (the left leg is the stance
leg of step 0). Time s, angles rad, lengths m, forces N (slope frame: x along the slope, y normal),
energies J.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import native
from .energy import energies
from .errors import Status
from .params import Params
from .step import Step, contact_advance, positions, step_from_out

LEFT, RIGHT = 0, 1


@dataclasses.dataclass
class Event:
    kind: str            # "heel_strike" | "toe_off" | "fall"
    time: float          # s
    step: int
    foot: int            # LEFT or RIGHT: the foot that strikes / lifts
    state: np.ndarray    # (8) model state (stance/swing ordering) at the event
    message: str = ""
    dissipated: float = math.nan   # J since t = 0 (dampers and impacts, this heel strike's included)
    hip_x: float = math.nan        # m along the slope, from the contact reference at t = 0
    impact_loss: float = 0.0       # J lost in this heel strike (0 for other events)


@dataclasses.dataclass
class Trajectory:
    params: Params
    t: np.ndarray              # (N,) s
    x: np.ndarray              # (N, 8) model state (theta, psi, L1, L2, rates)
    phase: np.ndarray          # (N,) 0 single stance, 1 double stance
    step: np.ndarray           # (N,) step index
    stance_leg: np.ndarray     # (N,) LEFT/RIGHT: physical leg that is the model's stance leg
    grf_stance: np.ndarray     # (N, 2) ground force on the stance foot (x, y), N
    grf_swing: np.ndarray      # (N, 2) on the swing / leading foot (zero in single stance)
    x0: np.ndarray             # (N,) stance contact reference along the slope, m
    kinetic: np.ndarray        # (N,) J
    elastic: np.ndarray
    gravitational: np.ndarray
    dissipated: np.ndarray     # damper + impact losses since t = 0, J
    impact: np.ndarray         # (N,) of which heel-strike impact losses, J
    events: list[Event]
    steps: list[Step]
    status: Status
    message: str
    hip_x: np.ndarray          # (N,) hip position along the slope, m
    step_lengths: list[float]  # hip advance of each completed step, m

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.elastic + self.gravitational + self.dissipated

    def physical(self) -> dict[str, np.ndarray]:
        """Leg angles (rad, from the slope normal, > 0 forward of the hip), lengths (m), rates and
        ground forces per physical leg: keys left_angle, right_angle, left_length, ..., grf_left, grf_right."""
        st = self.stance_leg == LEFT
        th, ps, L1, L2 = self.x[:, 0], self.x[:, 1], self.x[:, 2], self.x[:, 3]
        thd, psd, L1d, L2d = self.x[:, 4], self.x[:, 5], self.x[:, 6], self.x[:, 7]
        # hip joint angle of a leg: its foot's position ahead of the hip, as psi for the swing leg, -theta for the stance leg
        out = {
            "left_angle": np.where(st, -th, ps), "right_angle": np.where(st, ps, -th),
            "left_rate": np.where(st, -thd, psd), "right_rate": np.where(st, psd, -thd),
            "left_length": np.where(st, L1, L2), "right_length": np.where(st, L2, L1),
            "left_length_rate": np.where(st, L1d, L2d), "right_length_rate": np.where(st, L2d, L1d),
            "grf_left": np.where(st[:, None], self.grf_stance, self.grf_swing),
            "grf_right": np.where(st[:, None], self.grf_swing, self.grf_stance),
        }
        return out

    def cot_by_step(self) -> np.ndarray:
        """Cumulative COT after each completed step (eq. 30; Fig. 6)."""
        lost = np.cumsum([s.damper_loss + s.impact_loss for s in self.steps if s.ok])
        dist = np.cumsum(self.step_lengths)
        return lost / (self.params.Mtot * self.params.g * dist)


def simulate(params: Params, x0: np.ndarray, steps: int, rate_hz: float = 1000.0,
             opt: np.ndarray | None = None) -> Trajectory:
    """Walk `steps` steps from state x0 (8), sampled at rate_hz of simulated time."""
    if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= 1e5):
        raise ValueError(f"rate_hz must be in [1, 1e5], got {rate_hz}")
    dt = 1.0 / rate_hz
    o = native.options(sample_dt=dt) if opt is None else opt.copy()
    o[native.OPT_SAMPLE_DT] = dt
    P = params.vector()
    x = np.asarray(x0, dtype=float).copy()
    rows, stepidx, legs, x0s, imps = [], [], [], [], []
    t_off, xref, diss, imp = 0.0, 0.0, 0.0, 0.0
    events: list[Event] = []
    done: list[Step] = []
    lengths: list[float] = []
    status, message = Status.OK, "ok"
    for k in range(steps):
        cap = int(8.0 * rate_hz) + 16
        out, smp = native.step(P, o, x, sample_cap=cap)
        s = step_from_out(x, out)
        stance = LEFT if k % 2 == 0 else RIGHT
        swing = RIGHT if stance == LEFT else LEFT
        if len(smp):
            smp = smp.copy()
            smp[:, 0] += t_off
            # E_damp column -> cumulative dissipated energy; the impact loss counts from heel strike on
            imp_k = imp + np.where(smp[:, 1] > 0, s.impact_loss, 0.0)
            smp[:, 10] += diss + imp_k - imp
            imps.append(imp_k)
            rows.append(smp)
            stepidx.append(np.full(len(smp), k))
            legs.append(np.full(len(smp), stance))
            x0s.append(np.full(len(smp), xref))
        done.append(s)
        if not s.ok:
            status, message = s.status, s.status.reason
            events.append(Event("fall", t_off + float(out[native.OUT_FAIL_TIME]), k, stance, s.x_hs_minus, message))
            break
        hip0 = positions(params, s.x_start, xref)["hip"][0]
        adv = contact_advance(params, s.x_hs_minus)
        hip1 = positions(params, s.x_to, xref)["hip"][0]
        events.append(Event("heel_strike", t_off + s.t_hs, k, swing, s.x_hs_minus,
                            dissipated=diss + s.damper_loss_ssp + s.impact_loss,
                            hip_x=float(positions(params, s.x_hs_minus, xref)["hip"][0]), impact_loss=s.impact_loss))
        events.append(Event("toe_off", t_off + s.t_to, k, stance, s.x_to,
                            dissipated=diss + s.damper_loss + s.impact_loss, hip_x=float(hip1)))
        lengths.append(float(hip1 - hip0))
        diss += s.damper_loss + s.impact_loss
        imp += s.impact_loss
        xref += adv
        t_off += s.t_to
        x = s.x_next
    data = np.concatenate(rows) if rows else np.zeros((0, native.SAMPLE_WIDTH))
    xs = data[:, 2:10]
    x0a = np.concatenate(x0s) if x0s else np.zeros(0)
    e = energies(params, xs, x0a)
    return Trajectory(
        params=params, t=data[:, 0], x=xs, phase=data[:, 1].astype(int),
        step=np.concatenate(stepidx) if stepidx else np.zeros(0, int),
        stance_leg=np.concatenate(legs) if legs else np.zeros(0, int),
        grf_stance=data[:, 11:13], grf_swing=data[:, 13:15], x0=x0a,
        kinetic=e["kinetic"], elastic=e["elastic"], gravitational=e["gravitational"], dissipated=data[:, 10],
        impact=np.concatenate(imps) if imps else np.zeros(0),
        events=events, steps=done, status=status, message=message,
        hip_x=positions(params, xs, x0a)["hip"][0] if len(xs) else np.zeros(0), step_lengths=lengths)
