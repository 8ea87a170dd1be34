"""A deliberately plain reference for the step map and the gait search (issue 5's baseline).

The same equations as the core (rollover.model_gen's generated terms, rollover.foot.support for
D, D', D''), written the way most research code is: a Python right-hand side handed to
scipy.integrate.solve_ivp, scipy's own event location on its dense output, the impact map and the
double-stance KKT system built with numpy, and a Newton-Raphson with a forward-difference Jacobian
of 8 extra step maps per iteration. Nothing is cached, vectorised or compiled.

Integrator: Radau at rtol 1e-8, atol 1e-9. LSODA is 3x cheaper per step map but its P(x) is not
smooth at the 1e-9 level (its method and order switching): a forward-difference Jacobian with
h = 1e-6 is then off by 1e-2, and even h = 1e-5 misses the eigenvalues by 1e-4 (nominal) to 1e-2
(ra = 0.2). Radau's P is smooth enough for h = 1e-6, the core's step, and reaches the core's 1e-9
residual. Eigenvalues: see find_gait(eig=...). State x = (theta, psi, L1, L2, theta', psi', L1',
L2'); SI units.

    python bench/baseline.py            # cold nominal find_gait, compared with the core
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from rollover import foot, model_gen
from rollover.gait import NOMINAL_GUESS_B
from rollover.params import NOMINAL, Params

INTEGRATOR = "Radau"
RTOL = 1e-8
ATOL = 1e-9
FD_STEP = 1e-6          # forward-difference step of the Newton Jacobian (as the core)
EIG_FD_STEP = 1e-5      # central-difference step of the Jacobian whose eigenvalues are reported
TOL = 1e-9              # eq. (28): max|P(x) - x| < TOL, the core's criterion
MAX_ITER = 40
ALPHA = BETA = 20.0     # Baumgarte constants of double stance, 1/s (MODEL.md 5.3)
TMAX_SSP, TMAX_DSP, MIN_HIP = 3.0, 1.0, 0.4
IMPULSE_TOL = 1e-3      # trailing impulse below -IMPULSE_TOL |Lambda2| fails (as the core)

# leg swap T in the ordering (theta, psi, L1, L2, rates): theta+ = -psi, psi+ = -theta, L1+ = L2, ...
SWAP = np.zeros((8, 8))
for _i, (_j, _s) in enumerate([(1, -1), (0, -1), (3, 1), (2, 1), (5, -1), (4, -1), (7, 1), (6, 1)]):
    SWAP[_i, _j] = _s


class StepFailed(Exception):
    """P is undefined at this state (the reason is the message)."""


@dataclasses.dataclass
class Counters:
    rhs: int = 0        # right-hand-side evaluations (the integrator's and the events')
    steps: int = 0      # step maps


COUNT = Counters()


# ---------------------------------------------------------------------------------------------
# model terms at one state
def foot_terms(p: Params, y) -> tuple:
    """(D, D', D'') at theta and at -psi (the swing foot)."""
    return (*foot.support(p.ra, p.rb, y[0]), *foot.support(p.ra, p.rb, -y[1]))


def ssp_accel(p: Params, P: np.ndarray, y, f=None) -> np.ndarray:
    """Single stance, eq. (13): q'' from M(q) q'' = -(C q' + K + G)."""
    COUNT.rhs += 1
    f = foot_terms(p, y) if f is None else f
    M = model_gen.mass_matrix(y, P, f).reshape(4, 4)
    return np.linalg.solve(M, -model_gen.bias(y, P, f))


def ssp_normal_force(p: Params, P: np.ndarray, y) -> float:
    """N1 = F_tot,y in single stance."""
    f = foot_terms(p, y)
    return float(total_force(p, P, y, f, ssp_accel(p, P, y, f))[1])


def dsp_solve(p: Params, P: np.ndarray, y, f=None) -> tuple[np.ndarray, np.ndarray]:
    """Double stance: the acceleration-level KKT system with Baumgarte stabilisation
    (MODEL.md 5.3). Returns q'' and lambda (the ground force on foot 2, slope frame)."""
    COUNT.rhs += 1
    f = foot_terms(p, y) if f is None else f
    M = model_gen.mass_matrix(y, P, f).reshape(4, 4)
    h = model_gen.bias(y, P, f)
    Pit, pib, gap = model_gen.contact2(y, P, f)
    Pit = Pit.reshape(2, 4)
    A = np.zeros((6, 6))
    A[:4, :4] = M
    A[:4, 4:] = -Pit.T
    A[4:, :4] = Pit
    r = np.concatenate([-h, -pib - 2 * ALPHA * (Pit @ np.asarray(y[4:8])) - BETA ** 2 * np.array([0.0, gap[0]])])
    sol = np.linalg.solve(A, r)
    return sol[:4], sol[4:]


def dsp_forces(p: Params, P: np.ndarray, y) -> tuple[np.ndarray, np.ndarray]:
    """(F1, F2) in double stance: F2 = lambda, F1 = F_tot - lambda."""
    f = foot_terms(p, y)
    qdd, lam = dsp_solve(p, P, y, f)
    return total_force(p, P, y, f, qdd) - lam, lam


def total_force(p: Params, P, y, f, qdd) -> np.ndarray:
    """F_tot = sum_i m_i a_i - Mtot g_vec, g_vec = -g (sin a, cos a) (slope frame)."""
    Jf, hf = model_gen.grf_terms(y, P, f)
    return Jf.reshape(2, 4) @ qdd + hf + p.Mtot * p.g * np.array([math.sin(p.slope), math.cos(p.slope)])


def gap_of(P, y, f) -> float:
    return float(model_gen.contact2(y, P, f)[2][0])


def hip_height(P, y, f) -> float:
    return float(model_gen.positions(y, P, f, (0.0, 0.0))[1])


# ---------------------------------------------------------------------------------------------
# one step
def step_map(p: Params, x: np.ndarray, method: str = INTEGRATOR, rtol: float = RTOL,
             atol: float = ATOL) -> np.ndarray:
    """P(x) = T f2(f1(x)) (eq. 25). Raises StepFailed when the step is undefined."""
    COUNT.steps += 1
    P = p.vector()
    x = np.asarray(x, dtype=float)

    # ---- single stance until heel strike (eqs. 14-16) ----
    def ssp_rhs(t, y):
        return np.concatenate([y[4:], ssp_accel(p, P, y)])

    def heel_strike(t, y):           # MODEL.md 5.1's trick: -1 while the swing foot is behind the hip
        return gap_of(P, y, foot_terms(p, y)) if y[1] > 0 else -1.0
    heel_strike.terminal, heel_strike.direction = True, -1

    def flight(t, y):
        return ssp_normal_force(p, P, y)
    flight.terminal, flight.direction = True, -1

    def fall(t, y):
        return hip_height(P, y, foot_terms(p, y)) - MIN_HIP
    fall.terminal, fall.direction = True, -1

    def psi_zero(t, y):              # psi falling back below 0: a failure if the foot is clear then
        return y[1]
    psi_zero.terminal, psi_zero.direction = False, -1

    s1 = solve_ivp(ssp_rhs, (0.0, TMAX_SSP), x, method=method, rtol=rtol, atol=atol,
                   events=[heel_strike, flight, fall, psi_zero])
    if s1.status < 0:
        raise StepFailed(f"single stance: {s1.message}")
    for ye in s1.y_events[3]:
        if gap_of(P, ye, foot_terms(p, ye)) > 0:
            raise StepFailed("the swing leg fell back behind the hip with its foot clear")
    if len(s1.t_events[1]):
        raise StepFailed("flight")
    if len(s1.t_events[2]):
        raise StepFailed("fall")
    if not len(s1.t_events[0]):
        raise StepFailed("no heel strike within 3 s")
    t_hs, y = s1.t_events[0][0], s1.y_events[0][0].copy()

    # ---- heel-strike impact (MODEL.md 5.2) ----
    f = foot_terms(p, y)
    M = model_gen.mass_matrix(y, P, f).reshape(4, 4)
    Pit = model_gen.contact2(y, P, f)[0].reshape(2, 4)
    MiPi = np.linalg.solve(M, Pit.T)
    lam2 = -np.linalg.solve(Pit @ MiPi, Pit @ y[4:])
    dq = MiPi @ lam2
    Jf = model_gen.grf_terms(y, P, f)[0].reshape(2, 4)
    lam1 = Jf @ dq - lam2
    y[4:] += dq
    if lam1[1] < -IMPULSE_TOL * np.hypot(*lam2):
        raise StepFailed("negative trailing-foot impulse")
    F1, F2 = dsp_forces(p, P, y)
    if F1[1] <= 0 or F2[1] <= 0:
        raise StepFailed("a foot is unloaded just after heel strike")

    # ---- double stance until toe-off (N1 = 0) ----
    def dsp_rhs(t, y):
        return np.concatenate([y[4:], dsp_solve(p, P, y)[0]])

    def toe_off(t, y):
        return dsp_forces(p, P, y)[0][1]
    toe_off.terminal, toe_off.direction = True, -1

    def lead_lift(t, y):
        return dsp_forces(p, P, y)[1][1]
    lead_lift.terminal, lead_lift.direction = True, -1

    def fall2(t, y):
        return hip_height(P, y, foot_terms(p, y)) - MIN_HIP
    fall2.terminal, fall2.direction = True, -1

    s2 = solve_ivp(dsp_rhs, (0.0, TMAX_DSP), y, method=method, rtol=rtol, atol=atol,
                   events=[toe_off, lead_lift, fall2])
    if s2.status < 0:
        raise StepFailed(f"double stance: {s2.message}")
    if len(s2.t_events[1]) or len(s2.t_events[2]):
        raise StepFailed("leading foot lifted or fell in double stance")
    if not len(s2.t_events[0]):
        raise StepFailed("double stance longer than 1 s")
    return SWAP @ s2.y_events[0][0]


# ---------------------------------------------------------------------------------------------
# Newton-Raphson (eq. 27) with the same backtracking as rollover.gait.newton
def jacobian(p: Params, x: np.ndarray, px: np.ndarray, h: float = FD_STEP, **kw) -> np.ndarray:
    J = np.empty((8, 8))
    for j in range(8):
        xj = x.copy()
        xj[j] += h
        J[:, j] = (step_map(p, xj, **kw) - px) / h
    return J


def jacobian_central(p: Params, x: np.ndarray, h: float = EIG_FD_STEP, **kw) -> np.ndarray:
    """Central differences (16 step maps): truncation O(h^2). At rtol 1e-8 this is what the
    eigenvalues need; forward differences are off by up to 1e-3 for pointy feet (bench/README.md)."""
    J = np.empty((8, 8))
    for j in range(8):
        e = np.zeros(8)
        e[j] = h
        J[:, j] = (step_map(p, x + e, **kw) - step_map(p, x - e, **kw)) / (2 * h)
    return J


@dataclasses.dataclass
class Result:
    fixed_point: np.ndarray
    eigenvalues: np.ndarray      # sorted by decreasing modulus
    iterations: int
    residual: float
    converged: bool
    message: str = "ok"


def newton(p: Params, guess, tol: float = TOL, max_iter: int = MAX_ITER, h: float = FD_STEP,
           jacobian0: np.ndarray | None = None, **kw) -> tuple[np.ndarray, float, int, bool, str, np.ndarray | None, np.ndarray | None]:
    """Relaxed Newton-Raphson (eq. 27) with rollover.gait.newton's backtracking: the full step
    first, halved (up to 5 times) while P is undefined or the residual grows.
    `jacobian0` (e.g. the core's Jacobian, in the agreement test) replaces the finite-difference
    Jacobian while it contracts the residual tenfold per iteration (chord steps); the fixed point
    is decided by the residual test alone either way.
    Returns (x, residual, iterations, converged, message, last Jacobian, where it was taken)."""
    x = np.array(guess, dtype=float)
    px = step_map(p, x, **kw)
    res = float(np.max(np.abs(px - x)))
    it, msg, J, xJ = 0, "ok", None, None
    chord = jacobian0 is not None
    while res >= tol and it < max_iter:
        it += 1
        if chord:
            J, xJ = np.asarray(jacobian0, dtype=float), x.copy()
        else:
            J, xJ = jacobian(p, x, px, h, **kw), x.copy()
        dx = np.linalg.solve(np.eye(8) - J, px - x)
        nu, best = 1.0, None
        for _ in range(6):
            xt = x + nu * dx
            try:
                pxt = step_map(p, xt, **kw)
            except StepFailed as exc:
                msg = str(exc)
            else:
                rt = float(np.max(np.abs(pxt - xt)))
                if best is None or rt < best[2]:
                    best = (xt, pxt, rt)
                if rt < res:
                    break
            nu *= 0.5
        if best is None:
            if chord:
                chord = False
                continue
            return x, res, it, False, msg, J, xJ
        stalled = best[2] >= res       # no trial point improved: the integrator's noise floor
        if chord and best[2] > 0.1 * res:
            chord = False              # the given Jacobian no longer contracts: finite differences
            if stalled:
                continue
        x, px, res = best
        if stalled:
            break
    ok = res < tol
    return x, res, it, ok, "ok" if ok else (msg if msg != "ok" else f"no convergence, residual {res:.3g}"), J, xJ


def find_gait(p: Params = NOMINAL, guess=None, tol: float = TOL, max_iter: int = MAX_ITER,
              h: float = FD_STEP, eig: str = "forward", jacobian0: np.ndarray | None = None,
              **kw) -> Result:
    """Newton from `guess` (default the core's NOMINAL_GUESS_B) until max|P(x)-x| < tol, then the
    eigenvalues of the Jacobian at the converged point: eig="forward" recomputes the forward
    difference there (8 step maps, the plain way, what bench/run times); eig="central" uses
    central differences with EIG_FD_STEP (16 step maps; accurate to ~5e-6 at rtol 1e-8)."""
    x, res, it, ok, msg, J, xJ = newton(p, NOMINAL_GUESS_B if guess is None else guess, tol, max_iter, h,
                                        jacobian0, **kw)
    if not ok:
        return Result(x, np.zeros(0, complex), it, res, False, msg)
    if eig == "central":
        J = jacobian_central(p, x, **kw)
    else:
        J = jacobian(p, x, step_map(p, x, **kw), h, **kw)
    ev = np.linalg.eigvals(J)
    return Result(x, ev[np.argsort(-np.abs(ev))], it, res, True)


def continue_to(target: Params, start: Params, x_start, tol: float = TOL, max_step: float = 0.02,
                eig: str = "forward", **kw) -> Result:
    """Continuation in (ra, rb) from the fixed point x_start of `start` (MODEL.md sec. 6): equal
    steps of at most max_step m, a secant predictor, the intermediate points solved to 1e-7
    (as the core does), the last to tol."""
    n = max(1, math.ceil(max(abs(target.ra - start.ra), abs(target.rb - start.rb)) / max_step - 1e-12))
    x, x_prev, total = np.array(x_start, dtype=float), None, 0
    for i in range(1, n + 1):
        s = i / n
        p = target if i == n else start.replace(ra=start.ra + s * (target.ra - start.ra),
                                                 rb=start.rb + s * (target.rb - start.rb))
        pred = x if x_prev is None else 2 * x - x_prev
        if i < n:
            xn, res, it, ok, msg, _, _ = newton(p, pred, max(tol, 1e-7), **kw)
            total += it
            if not ok:
                return Result(xn, np.zeros(0, complex), total, res, False, f"{msg} at s={s:.2f}")
            x_prev, x = x, xn
        else:
            r = find_gait(p, pred, tol, eig=eig, **kw)
            r.iterations += total
            return r
    raise AssertionError


def main(argv: list[str]) -> int:
    """Cold nominal find_gait in the baseline, compared with the core."""
    from rollover import gait as core
    method = argv[0] if argv else INTEGRATOR
    t0 = time.perf_counter()
    r = find_gait(NOMINAL, method=method)
    dt = time.perf_counter() - t0
    print(f"baseline ({method}, rtol {RTOL:g}, atol {ATOL:g}, FD h {FD_STEP:g}): {dt:.2f} s, "
          f"{r.iterations} iterations, residual {r.residual:.2e}, {COUNT.steps} step maps, "
          f"{COUNT.rhs} rhs evaluations, converged={r.converged}")
    g = core.find_gait(NOMINAL)
    ec = np.linalg.eigvals(jacobian_central(NOMINAL, r.fixed_point, method=method))
    print("max |x*_b - x*_core|            %.3e" % np.max(np.abs(r.fixed_point - g.fixed_point)))
    print("|eig| baseline (forward)", np.array2string(np.abs(r.eigenvalues[:4]), precision=7))
    print("|eig| baseline (central)", np.array2string(np.sort(np.abs(ec))[::-1][:4], precision=7))
    print("|eig| core              ", np.array2string(np.abs(g.eigenvalues[:4]), precision=7))
    for name, e in (("forward", r.eigenvalues), ("central", ec)):
        d = np.max(np.abs(np.sort(np.abs(e)) - np.sort(np.abs(g.eigenvalues))))
        print(f"max ||eig_b| - |eig_core|| ({name})  {d:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
