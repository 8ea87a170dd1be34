"""The step map P = T o f2 o f1 (paper eq. 25) and what one step tells a designer.

`take_step` runs one step in the compiled core (single stance, heel strike, double stance,
toe-off, leg swap) and returns a `Step` with the events, the impact, the energy lost and the
ground-force extremes. Lengths m, times s, energies J, forces N, angles rad.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from . import foot, model_gen, native
from .errors import Status
from .params import Params

# state ordering x = (theta, psi, L1, L2, theta', psi', L1', L2')
LEG_SWAP = np.zeros((8, 8))
for _i, (_j, _s) in enumerate([(1, -1), (0, -1), (3, 1), (2, 1), (5, -1), (4, -1), (7, 1), (6, 1)]):
    LEG_SWAP[_i, _j] = _s     # eq. (24) permuted to the public ordering: theta+ = -psi, L1+ = L2, ...

DEFAULT_OPTIONS = native.options()


@dataclasses.dataclass(frozen=True)
class Step:
    status: Status
    x_start: np.ndarray        # (8) state at the start of single stance
    x_next: np.ndarray         # (8) state after toe-off and the leg swap: P(x_start)
    t_hs: float                # heel-strike time, s from the step start
    t_to: float                # toe-off time = step period, s
    x_hs_minus: np.ndarray     # (8) just before the impact
    x_hs_plus: np.ndarray      # (8) just after it
    x_to: np.ndarray           # (8) at toe-off, before the swap
    impulse_lead: np.ndarray   # (2) HS impulse on the leading foot (x, y), N s
    impulse_trail: np.ndarray  # (2) on the trailing foot
    impact_loss: float         # kinetic energy lost at heel strike, J
    damper_loss: float         # energy dissipated by the leg dampers over the step, J
    damper_loss_ssp: float     # of which in single stance, J
    peak_lead_normal: float    # peak normal force on the leading foot in double stance (incl. just after HS), N
    peak_stance_force: float   # max N1 in SSP and max(N1, N2) in DSP, N
    required_friction: float   # max |Fx/N| while N > 0.05 Mtot g
    max_penetration: float     # deepest swing-foot penetration below ground in SSP (scuffing, ignored), m
    n_rhs: int

    @property
    def ok(self) -> bool:
        return self.status == Status.OK


def take_step(params: Params, x: np.ndarray, opt: np.ndarray | None = None) -> Step:
    out, _ = native.step(params.vector(), DEFAULT_OPTIONS if opt is None else opt, x)
    return step_from_out(np.asarray(x, dtype=float), out)


def step_from_out(x: np.ndarray, out: np.ndarray) -> Step:
    def v(i: int, n: int = 8) -> np.ndarray:
        return out[i:i + n].copy()
    return Step(
        status=Status(int(out[native.OUT_STATUS])), x_start=x.copy(), x_next=v(native.OUT_X_NEXT),
        t_hs=float(out[native.OUT_T_HS]), t_to=float(out[native.OUT_T_TO]),
        x_hs_minus=v(native.OUT_X_HS_MINUS), x_hs_plus=v(native.OUT_X_HS_PLUS), x_to=v(native.OUT_X_TO),
        impulse_lead=v(native.OUT_LAMBDA2, 2), impulse_trail=v(native.OUT_LAMBDA1, 2),
        impact_loss=float(out[native.OUT_DE_IMPACT]), damper_loss=float(out[native.OUT_EDAMP_TOTAL]),
        damper_loss_ssp=float(out[native.OUT_EDAMP_SSP]),
        peak_lead_normal=float(out[native.OUT_PEAK_N2]), peak_stance_force=float(out[native.OUT_PEAK_N_STANCE]),
        required_friction=float(out[native.OUT_MAX_FRICTION]),
        max_penetration=float(max(0.0, -out[native.OUT_MIN_GAP])) if np.isfinite(out[native.OUT_MIN_GAP]) else 0.0,
        n_rhs=int(out[native.OUT_NRHS]),
    )


def step_map(params: Params, x: np.ndarray, opt: np.ndarray | None = None) -> tuple[np.ndarray, Status]:
    """P(x) (eq. 25) and the step's status."""
    out, _ = native.step(params.vector(), DEFAULT_OPTIONS if opt is None else opt, x)
    return out[native.OUT_X_NEXT:native.OUT_X_NEXT + 8].copy(), Status(int(out[native.OUT_STATUS]))


def foot_terms(params: Params, x: np.ndarray) -> tuple[tuple, tuple]:
    """(D, D', D'') at theta and at -psi, and (X(theta), X(-psi)) for states x (..., 8)."""
    x = np.asarray(x, dtype=float)
    th, ps = x[..., 0], x[..., 1]
    ft = foot.support(params.ra, params.rb, th)
    fp = foot.support(params.ra, params.rb, -ps)
    X = (foot.centre_offset(params.ra, params.rb, th), foot.centre_offset(params.ra, params.rb, -ps))
    return (*ft, *fp), X


def positions(params: Params, x: np.ndarray, x0: float = 0.0) -> dict[str, np.ndarray]:
    """Slope-frame positions (2, ...) of hip, stance foot mass, swing centre, swing foot mass, m."""
    x = np.asarray(x, dtype=float)
    f, X = foot_terms(params, x)
    pos = model_gen.positions(np.moveaxis(x, -1, 0), params.vector(), f, X)
    names = ("hip", "m1", "c2", "m2")
    return {n: np.stack([pos[2 * i] + x0, pos[2 * i + 1]]) for i, n in enumerate(names)}


def contact_advance(params: Params, x_hs: np.ndarray) -> float:
    """x0_2 - x0: where the leading foot's contact reference lands relative to the stance one, m."""
    pos = positions(params, x_hs)
    return float(pos["c2"][0] - foot.centre_offset(params.ra, params.rb, -x_hs[1]))


def hip_advance(params: Params, step: Step) -> float:
    """Hip displacement along the slope from the step start to toe-off, m (MODEL.md sec. 7)."""
    return float(positions(params, step.x_to)["hip"][0] - positions(params, step.x_start)["hip"][0])
