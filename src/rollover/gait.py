"""Gaits: fixed points of the step map, their stability and what a designer reads off them.

Owns the relaxed Newton-Raphson of eq. (27) with the convergence test of eq. (28), the Jacobian
of P by finite differences, the eigenvalues of eq. (29), continuation from the nominal gait for
cold starts, and the `Gait` record. SI units; angles rad.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, Sequence

import numpy as np

from . import step as stepmod
from .errors import Status
from .params import NOMINAL, Params

TOL = 1e-9                 # eq. (28): max_i |P(x)_i - x_i| < TOL (mixed units, as in MODEL.md sec. 6)
FD_STEP = 1e-7             # forward-difference step of the Jacobian (1e-6 leaves a 2e-4 truncation
                           # error in |eig| for ra < rb; 1e-7: 2e-5; bench/README.md)
MAX_ITER = 40
# A cold-start guess for the nominal biped, option B (MODEL.md sec. 6; 11 NR iterations).
NOMINAL_GUESS_B = np.array([-0.35, -0.40, 0.97, 0.985, 0.9, -0.9, 0.0, 0.0])
NOMINAL_GUESS_A = np.array([-0.25, -0.25, 0.97, 0.97, 0.6, 0.0, 0.0, 0.0])
CONTINUATION_STEP = 0.02   # m in ra, rb (MODEL.md sec. 6: steps over ~0.02 m can leave P's domain)
# Corrector distance beyond which a continuation step is taken to have jumped to another gait
# (some feet have two: e.g. rb = 0.02 m, ra = 0.08-0.18 m, a second, unstable gait with a 0.99 s
# period beside the 1.2 s one). Mixed units, like eq. (28): neighbouring grid points 0.01-0.02 m
# apart differ by ~0.01-0.03 in the state.
BRANCH_JUMP = 0.06
# Relative change of the step period beyond which a step has changed gait: two gaits can lie close
# in state and far apart in period (heel strike at the first or at a later ground contact).
PERIOD_JUMP = 0.05


@dataclasses.dataclass(frozen=True)
class Gait:
    """A fixed point x* = P(x*) and its properties (or why none was found)."""

    params: Params
    found: bool
    status: Status
    message: str
    fixed_point: np.ndarray          # (8) theta, psi [rad], L1, L2 [m], rates [rad/s, m/s] at the step start
    eigenvalues: np.ndarray          # (8) complex, of the Jacobian of P at x* (eq. 29)
    iterations: int
    residual: float                  # max|P(x) - x| at the returned point
    velocity: float = math.nan       # m/s, step length / step period
    step_length: float = math.nan    # m, hip advance along the slope over one step
    step_period: float = math.nan    # s, start of single stance to toe-off
    cot: float = math.nan            # (damper + impact losses) / (Mtot g step length), eq. (30)
    impact_loss: float = math.nan    # J per step
    damper_loss: float = math.nan    # J per step
    peak_grf: float = math.nan       # N, peak normal force on the leading foot in double stance
    peak_stance_force: float = math.nan   # N
    required_friction: float = math.nan   # max |Fx/N|
    max_penetration: float = math.nan     # m, swing-foot scuffing depth (ignored by the model)
    t_heel_strike: float = math.nan       # s
    jacobian: np.ndarray | None = None

    @property
    def max_abs_eigenvalue(self) -> float:
        return float(np.max(np.abs(self.eigenvalues))) if self.eigenvalues.size else math.nan

    @property
    def stable(self) -> bool:
        return bool(self.found and self.max_abs_eigenvalue < 1.0)

    @property
    def peak_grf_normalized(self) -> float:
        return self.peak_grf / (self.params.Mtot * self.params.g)

    @property
    def cot_limit(self) -> float:
        """sin|a| (eq. 31): what COT must equal on a periodic gait."""
        return abs(math.sin(self.params.slope))

    def as_dict(self) -> dict:
        """Plain JSON-ready view (the CLI's --json keys and more)."""
        return {
            "found": self.found, "stable": self.stable, "status": self.status.name.lower(),
            "message": self.message,
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "max_abs_eigenvalue": _f(self.max_abs_eigenvalue),
            "fixed_point": [float(v) for v in self.fixed_point],
            "velocity_mps": _f(self.velocity), "step_length_m": _f(self.step_length),
            "step_period_s": _f(self.step_period), "cot": _f(self.cot), "peak_grf_n": _f(self.peak_grf),
            "peak_grf_body_weights": _f(self.peak_grf_normalized),
            "peak_stance_force_n": _f(self.peak_stance_force), "required_friction": _f(self.required_friction),
            "impact_loss_j": _f(self.impact_loss), "damper_loss_j": _f(self.damper_loss),
            "iterations": self.iterations, "residual": _f(self.residual),
            "ra_m": self.params.ra, "rb_m": self.params.rb, "slope_deg": self.params.slope_deg,
        }


def _f(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class _Cancelled(Exception):
    pass


def jacobian(params: Params, x: np.ndarray, px: np.ndarray | None = None,
             h: float = FD_STEP) -> tuple[np.ndarray, Status]:
    """Forward-difference Jacobian of P at x (8 step maps in one native call)."""
    from . import native
    if px is None:
        px, st = stepmod.step_map(params, x)
        if st != Status.OK:
            return np.full((8, 8), np.nan), st
    X = np.repeat(x[None, :], 8, axis=0) + h * np.eye(8)
    Y, sts = native.step_many(params.vector(), stepmod.DEFAULT_OPTIONS, X)
    bad = [int(s) for s in sts if s != 0]
    if bad:
        return np.full((8, 8), np.nan), Status(bad[0])
    return (Y - px[None, :]).T / h, Status.OK


def newton(params: Params, guess: np.ndarray, tol: float = TOL, max_iter: int = MAX_ITER,
           should_stop: Callable[[], bool] | None = None,
           jacobian0: np.ndarray | None = None) -> tuple[np.ndarray, float, int, Status, np.ndarray | None]:
    """Relaxed Newton-Raphson, eq. (27): x+ = x + nu (I - dP)^-1 (P(x) - x), until eq. (28).

    The relaxation nu is chosen per iteration by backtracking: the full step (nu = 1) first, halved
    (up to 5 times) while P is undefined at the trial point or the residual grows. This keeps the
    fast convergence of nu = 1 near the solution and the robustness of MODEL.md's nu = 0.5 far
    from it.

    The Jacobian is kept between iterations while it still contracts the residual at least
    tenfold per iteration (the chord method: one step map per iteration instead of nine), and is
    recomputed by finite differences when it does not. `jacobian0` (e.g. that of a neighbouring
    gait in a sweep) seeds it. The fixed point is the same either way: only eq. (28) decides.
    Returns (x, residual, iterations, status, the last finite-difference Jacobian or None).
    """
    x = np.asarray(guess, dtype=float).copy()
    px, st = stepmod.step_map(params, x)
    if st != Status.OK:
        return x, math.inf, 0, st, None
    res = float(np.max(np.abs(px - x)))
    J = None if jacobian0 is None else np.asarray(jacobian0, dtype=float)
    fresh = False                       # J was computed at the current iterate
    J_fd = None
    for it in range(1, max_iter + 1):
        if should_stop is not None and should_stop():
            raise _Cancelled
        if res < tol:
            return x, res, it - 1, Status.OK, J_fd
        if J is None:
            J, st = jacobian(params, x, px)
            if st != Status.OK:
                return x, res, it, st, None
            fresh, J_fd = True, J
        try:
            dx = np.linalg.solve(np.eye(8) - J, px - x)
        except np.linalg.LinAlgError:
            if fresh:
                return x, res, it, Status.NO_CONVERGENCE, J_fd
            J = None
            continue
        nu, best = 1.0, None
        for _ in range(6):
            xt = x + nu * dx
            pxt, st = stepmod.step_map(params, xt)
            if st == Status.OK:
                rt = float(np.max(np.abs(pxt - xt)))
                if best is None or rt < best[2]:
                    best = (xt, pxt, rt)
                if rt < res:
                    break
            nu *= 0.5
            if not fresh:        # an old Jacobian that fails the full step is not worth halving
                break
        if best is None or (not fresh and best[2] >= res):
            if fresh:
                return x, res, it, st if best is None else Status.NO_CONVERGENCE, J_fd
            J = None             # recompute at this iterate and retry
            continue
        contraction = best[2] / res
        x, px, res = best
        if not math.isfinite(res):
            return x, res, it, Status.INTERNAL_ERROR, J_fd
        fresh = False
        if contraction > 0.1:
            J = None
    return x, res, max_iter, (Status.OK if res < tol else Status.NO_CONVERGENCE), J_fd


def describe(params: Params, x: np.ndarray, residual: float, iterations: int,
             J: np.ndarray | None = None) -> Gait:
    """Build the Gait record at a converged fixed point x (Jacobian recomputed there if not given)."""
    s = stepmod.take_step(params, x)
    if J is None:
        J, st = jacobian(params, x, s.x_next)
        if st != Status.OK:
            return failed(params, st, f"the Jacobian at the fixed point is undefined: {st.reason}", x, iterations, residual)
    eig = np.linalg.eigvals(J)
    eig = eig[np.argsort(-np.abs(eig))]
    length = stepmod.hip_advance(params, s)
    lost = s.damper_loss + s.impact_loss
    return Gait(params=params, found=True, status=Status.OK, message="ok", fixed_point=x.copy(),
                eigenvalues=eig, iterations=iterations, residual=residual,
                velocity=length / s.t_to, step_length=length, step_period=s.t_to,
                cot=lost / (params.Mtot * params.g * length), impact_loss=s.impact_loss,
                damper_loss=s.damper_loss, peak_grf=s.peak_lead_normal, peak_stance_force=s.peak_stance_force,
                required_friction=s.required_friction, max_penetration=s.max_penetration,
                t_heel_strike=s.t_hs, jacobian=J)


def failed(params: Params, status: Status, message: str, x: np.ndarray | None = None,
           iterations: int = 0, residual: float = math.nan) -> Gait:
    return Gait(params=params, found=False, status=status, message=message,
                fixed_point=np.full(8, np.nan) if x is None else np.asarray(x, dtype=float).copy(),
                eigenvalues=np.zeros(0, dtype=complex), iterations=iterations, residual=residual)


def solve(params: Params, guess: np.ndarray, tol: float = TOL, max_iter: int = MAX_ITER,
          should_stop: Callable[[], bool] | None = None, jacobian0: np.ndarray | None = None) -> Gait:
    """Newton from one guess; the Gait record, or why it failed."""
    try:
        x, res, it, st, J = newton(params, guess, tol, max_iter, should_stop, jacobian0)
    except _Cancelled:
        return failed(params, Status.CANCELLED, "cancelled")
    if st != Status.OK:
        return failed(params, st, f"{st.reason} (after {it} Newton iterations, residual {res:.3g})", x, it, res)
    return describe(params, x, res, it)


def nominal_guess(params: Params) -> np.ndarray:
    return NOMINAL_GUESS_B.copy() if params.leg_ref == "B" else NOMINAL_GUESS_A.copy()


_LINEAR = ("l", "ra", "rb", "slope")            # may be zero: interpolated linearly
_GEOMETRIC = ("M", "m", "k", "b", "Lnat", "g")  # positive scales: interpolated geometrically (b if > 0)
MAX_CONTINUATION_STEPS = 400


def _geometric(name: str, a: float, b: float) -> bool:
    return name in _GEOMETRIC and a > 0 and b > 0


def homotopy(start: Params, target: Params) -> Callable[[float], Params]:
    """Params on the path from start (s = 0) to target (s = 1): linear in the foot radii, the
    slope and l, geometric in the positive scales (masses, stiffness, damping, length, g)."""
    def at(s: float) -> Params:
        if s >= 1:
            return target
        vals = {}
        for n in _LINEAR + _GEOMETRIC:
            a, b = getattr(start, n), getattr(target, n)
            vals[n] = float(a * (b / a) ** s) if _geometric(n, a, b) else float(a + s * (b - a))
        return target.replace(**vals)
    return at


def continuation_steps(start: Params, target: Params, max_step: float = CONTINUATION_STEP) -> int:
    """How many equal steps of the homotopy keep each change small: foot radii within max_step
    (m), the slope within 0.3 deg, l within 0.01 m, the scales within a factor 1.1 per step."""
    d = max(abs(target.ra - start.ra), abs(target.rb - start.rb)) / max_step
    d = max(d, abs(math.degrees(target.slope - start.slope)) / 0.3, abs(target.l - start.l) / 0.01)
    for n in _GEOMETRIC:
        a, b = getattr(start, n), getattr(target, n)
        if _geometric(n, a, b):
            d = max(d, abs(math.log(b / a)) / math.log(1.1))
        else:
            d = max(d, abs(b - a) / max(abs(a), abs(b), 1e-300) / 0.1)
    return max(1, math.ceil(d - 1e-9))


def continue_to(target: Params, start_params: Params, start_x: np.ndarray, tol: float = TOL,
                max_iter: int = MAX_ITER, should_stop: Callable[[], bool] | None = None,
                max_halvings: int = 4, jacobian0: np.ndarray | None = None) -> Gait:
    """Follow the fixed point start_x of start_params to `target` along the straight parameter
    path, in steps within CONTINUATION_STEP, with a secant predictor and step halving when
    Newton leaves P's domain."""
    path = homotopy(start_params, target)
    n = continuation_steps(start_params, target)
    if n > MAX_CONTINUATION_STEPS:
        return failed(target, Status.NO_CONVERGENCE,
                      f"these parameters are too far from any solved gait ({n} continuation steps; "
                      f"at most {MAX_CONTINUATION_STEPS}): give a guess, or approach them in stages")
    s, ds = 0.0, 1.0 / n
    x_prev, s_prev = None, None
    x = np.asarray(start_x, dtype=float).copy()
    halvings = 0
    total_it = 0
    J = jacobian0
    note = ""
    period_prev = stepmod.take_step(start_params, x).t_to if continuation_steps(start_params, target) <= MAX_CONTINUATION_STEPS else None
    while True:
        s_new = min(1.0, s + ds)
        pred = x if x_prev is None else x + (x - x_prev) * (s_new - s) / (s - s_prev)
        final = s_new >= 1.0 - 1e-12
        p_new = target if final else path(s_new)
        try:
            xn, res, it, st, Jn = newton(p_new, pred, tol if final else max(tol, 1e-7), max_iter, should_stop, J)
        except _Cancelled:
            return failed(target, Status.CANCELLED, "cancelled")
        total_it += it
        jumped = False
        if st == Status.OK:
            period = stepmod.take_step(p_new, xn).t_to
            jumped = (float(np.max(np.abs(xn - pred))) > BRANCH_JUMP
                      or (period_prev is not None and abs(period - period_prev) > PERIOD_JUMP * period_prev))
        if jumped and halvings < max_halvings:
            halvings += 1            # a smaller step keeps Newton on the branch it follows
            ds *= 0.5
            continue
        if jumped:
            note = " (the corrector jumped more than BRANCH_JUMP from the prediction even in small steps: another gait branch may have been reached)"
        if st != Status.OK:
            J = None
            if halvings >= max_halvings:
                where = "" if n == 1 and halvings == 0 else f" (continuation from ra={start_params.ra:.4g}, rb={start_params.rb:.4g} m stopped at {s:.0%} of the path)"
                return failed(target, st, f"{st.reason}{where}", xn, total_it, res)
            halvings += 1
            ds *= 0.5
            continue
        if final:
            gait = describe(target, xn, res, total_it)
            if note:
                gait = dataclasses.replace(gait, message="ok" + note)
            remember(gait)
            return gait
        x_prev, s_prev, x, s = x, s, xn, s_new
        period_prev = period
        J = Jn if Jn is not None else J


def find_gait(params: Params = NOMINAL, guess: Sequence[float] | None = None, tol: float = TOL,
              max_iter: int = MAX_ITER, should_stop: Callable[[], bool] | None = None,
              guess_params: Params | None = None, guess_jacobian: np.ndarray | None = None,
              time_budget_s: float | None = None) -> Gait:
    """The gait of `params`.

    * guess and guess_params given: the guess is the fixed point of guess_params (a solved
      neighbour), followed to params by continuation.
    * guess alone: Newton from it.
    * neither, or the above failed: continuation from the nearest gait solved so far in this
      process (the nominal gait, solved from a built-in guess, at the least). This is the cold
      start: it needs no guess for any foot where a gait is connected to the nominal one.
    `guess_jacobian` (the Jacobian of P at the guess, e.g. a neighbour's) saves Newton work.
    `time_budget_s` bounds the wall time (checked between Newton iterations; one step map is a
    few ms, a very stiff biped's up to ~1 s): past it the answer is NO_CONVERGENCE with that reason.
    `should_stop()` is polled between Newton iterations (cancellation)."""
    if time_budget_s is not None:
        deadline = time.monotonic() + time_budget_s
        outer = should_stop
        expired = []

        def should_stop() -> bool:
            if outer is not None and outer():
                return True
            if time.monotonic() > deadline:
                expired.append(True)
                return True
            return False
        g = find_gait(params, guess, tol, max_iter, should_stop, guess_params, guess_jacobian)
        if expired and g.status == Status.CANCELLED:
            return failed(params, Status.NO_CONVERGENCE, f"time budget of {time_budget_s:g} s exhausted before convergence")
        return g
    if guess is not None:
        g = np.asarray(guess, dtype=float)
        if g.shape != (8,) or not np.all(np.isfinite(g)):
            return failed(params, Status.INVALID_REQUEST, "the initial guess must be 8 finite numbers")
        if guess_params is not None:
            gait = continue_to(params, guess_params, g, tol, max_iter, should_stop, jacobian0=guess_jacobian)
        else:
            gait = solve(params, g, tol, max_iter, should_stop, jacobian0=guess_jacobian)
            if gait.found:
                remember(gait)
        if gait.found or gait.status == Status.CANCELLED:
            return gait
    base = nominal_gait(params.leg_ref)
    if not base.found:
        return base
    start_p, start_x, start_J = nearest_known(params, base)
    if start_p == params:      # solved before in this process (the nominal gait, say)
        if start_p is base.params:
            return base
        return solve(params, start_x, tol, max_iter, should_stop, jacobian0=start_J)
    return continue_to(params, start_p, start_x, tol, max_iter, should_stop, jacobian0=start_J)


# Gaits solved in this process, for cold starts: (params, fixed point). Bounded; oldest dropped.
_ATLAS: list[tuple[Params, np.ndarray, np.ndarray | None]] = []
ATLAS_SIZE = 4096


def remember(g: Gait) -> None:
    if g.found:
        _ATLAS.append((g.params, g.fixed_point.copy(), g.jacobian))
        if len(_ATLAS) > ATLAS_SIZE:
            del _ATLAS[: len(_ATLAS) - ATLAS_SIZE]


def nearest_known(params: Params, base: Gait) -> tuple[Params, np.ndarray, np.ndarray | None]:
    """The solved gait closest to params in continuation steps (ties: the most recent):
    (its params, fixed point, Jacobian)."""
    best = (continuation_steps(base.params, params), base.params, base.fixed_point, base.jacobian)
    for p, x, J in reversed(_ATLAS):
        if p.leg_ref != params.leg_ref:
            continue
        n = continuation_steps(p, params)
        if n < best[0]:
            best = (n, p, x, J)
    return best[1], best[2], best[3]


_NOMINAL_CACHE: dict[tuple, Gait] = {}


def nominal_gait(leg_ref: str = "B") -> Gait:
    """The Table I gait (computed once per process from the built-in guess)."""
    key = (leg_ref,)
    if key not in _NOMINAL_CACHE:
        p = NOMINAL.replace(leg_ref=leg_ref)
        _NOMINAL_CACHE[key] = solve(p, nominal_guess(p))
    return _NOMINAL_CACHE[key]
