"""Equations of motion (eq. 13), impact, double stance (eqs. 18-22): invariants and independent checks."""
import math

import numpy as np
import pytest

from rollover import foot, model_gen, native
from rollover.params import NOMINAL, Params
from rollover.simulate import simulate
from rollover.step import positions, take_step

STATES = [np.array([-0.3, -0.35, 0.97, 0.99, 1.1, -1.0, -0.2, 0.3]),
          np.array([0.2, 0.3, 0.96, 0.95, 0.8, 0.5, 0.1, -0.4]),
          np.array([0.05, -0.1, 1.0, 1.01, 0.3, 2.0, 0.05, 0.0])]
SHAPES = [(0.363, 0.363), (0.4, 0.05), (0.05, 0.4), (0.0, 0.0), (0.0, 0.3)]


def lagrangian(p: Params, q, qd):
    """L = T - V from MODEL.md sec. 3 by hand, with x_roll from the elliptic integral (independent of sympy)."""
    th, ps, L1, L2 = q
    e = p.e
    cx, cy = foot.centre(p.ra, p.rb, th)
    u1 = np.array([np.sin(th), np.cos(th)])
    w2 = np.array([np.sin(ps), -np.cos(ps)])
    C1 = np.array([float(cx), float(cy)])

    def pos(qq):
        th_, ps_, L1_, L2_ = qq
        cx_, cy_ = foot.centre(p.ra, p.rb, th_)
        C = np.array([float(cx_), float(cy_)])
        u = np.array([np.sin(th_), np.cos(th_)])
        w = np.array([np.sin(ps_), -np.cos(ps_)])
        H = C + (L1_ - e) * u
        return [H, C + (p.l - p.rb) * u, H + (L2_ - e - p.l + p.rb) * w]

    del C1, u1, w2
    h = 1e-7
    P0 = pos(q)
    vel = [np.zeros(2) for _ in P0]
    for j in range(4):
        dq = np.zeros(4)
        dq[j] = h
        Pp, Pm = pos(q + dq), pos(q - dq)
        for i in range(3):
            vel[i] += (Pp[i] - Pm[i]) / (2 * h) * qd[j]
    masses = [p.M, p.m, p.m]
    T = 0.5 * sum(mi * v @ v for mi, v in zip(masses, vel))
    V = p.g * sum(mi * (r[0] * math.sin(p.slope) + r[1] * math.cos(p.slope)) for mi, r in zip(masses, P0))
    V += 0.5 * p.k * ((L1 - p.Lnat) ** 2 + (L2 - p.Lnat) ** 2)
    return T - V


@pytest.mark.parametrize("ra,rb", SHAPES)
@pytest.mark.parametrize("x", STATES)
def test_eom_satisfies_euler_lagrange_by_finite_differences(ra, rb, x):
    p = NOMINAL.replace(ra=ra, rb=rb)
    dy, _, rc = native.evaluate(p.vector(), native.options(), native.PHASE_SSP, x)
    assert rc == 0
    q, qd, qdd = x[:4], x[4:], dy[4:8]
    h = 1e-4

    def dL_dqd(qq, vv):
        out = np.zeros(4)
        for j in range(4):
            d = np.zeros(4)
            d[j] = h
            out[j] = (lagrangian(p, qq, vv + d) - lagrangian(p, qq, vv - d)) / (2 * h)
        return out

    # d/dt dL/dqd along (qd, qdd), central differences in time
    dt = 1e-4
    ddt = (dL_dqd(q + dt * qd + 0.5 * dt**2 * qdd, qd + dt * qdd)
           - dL_dqd(q - dt * qd + 0.5 * dt**2 * qdd, qd - dt * qdd)) / (2 * dt)
    dL_dq = np.zeros(4)
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        dL_dq[j] = (lagrangian(p, q + d, qd) - lagrangian(p, q - d, qd)) / (2 * h)
    damping = np.array([0.0, 0.0, p.b * qd[2], p.b * qd[3]])
    residual = ddt - dL_dq + damping
    scale = p.Mtot * p.g        # generalized forces are of the order of the weight (N, N m)
    np.testing.assert_allclose(residual, 0.0, atol=1e-5 * scale)


def test_mass_matrix_matches_model_md_entries():
    p = NOMINAL.replace(ra=0.3, rb=0.2)
    x = STATES[0]
    th, ps, L1, L2 = x[:4]
    f = (*foot.support(p.ra, p.rb, th), *foot.support(p.ra, p.rb, -ps))
    Mq = np.array(model_gen.mass_matrix(x, p.vector(), f)).reshape(4, 4)
    sigma = L2 - p.e - p.l + p.rb
    D = f[0]
    assert np.allclose(Mq, Mq.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(Mq) > 0)
    assert Mq[1, 1] == pytest.approx(p.m * sigma**2, rel=1e-13)
    assert Mq[1, 3] == pytest.approx(0.0, abs=1e-13)
    assert Mq[2, 2] == pytest.approx(p.M + p.m, rel=1e-13)
    assert Mq[2, 3] == pytest.approx(-p.m * math.cos(th + ps), rel=1e-13)
    assert Mq[3, 3] == pytest.approx(p.m, rel=1e-13)
    assert Mq[0, 2] == pytest.approx((p.M + p.m) * p.ra**2 * math.sin(th) / D, rel=1e-12)
    assert Mq[1, 2] == pytest.approx(p.m * sigma * math.sin(th + ps), rel=1e-12)


def test_single_stance_conserves_energy_without_damping(nominal_gait):
    p = NOMINAL.replace(b=0.0)
    tr = simulate(p, nominal_gait.fixed_point, 1)
    ssp = tr.phase == 0
    assert ssp.sum() > 500                      # at least half a second of single stance
    E = tr.kinetic[ssp] + tr.elastic[ssp] + tr.gravitational[ssp]
    assert np.ptp(E) / np.abs(E).mean() < 1e-7
    assert np.all(tr.dissipated[ssp] == 0)


def test_energy_sum_is_constant_within_a_step_and_drops_at_heel_strike(nominal_gait):
    tr = simulate(NOMINAL, nominal_gait.fixed_point, 3)
    conservative = tr.kinetic + tr.elastic + tr.gravitational
    damped = conservative + (tr.dissipated - tr.impact)    # Fig. 5's sum: jumps at HS by the impact loss
    for k in range(3):
        s = tr.steps[k]
        for ph in (0, 1):
            m = (tr.step == k) & (tr.phase == ph)
            assert np.ptp(damped[m]) < 1e-8
            assert np.ptp(tr.total[m]) < 1e-8
        drop = damped[(tr.step == k) & (tr.phase == 0)][-1] - damped[(tr.step == k) & (tr.phase == 1)][0]
        assert drop == pytest.approx(s.impact_loss, abs=1e-8)
        assert s.impact_loss > 0
    assert np.ptp(tr.total) < 1e-8                    # with impact losses booked, nothing is unaccounted
    assert tr.dissipated[-1] > 20 * 3                # dampers take ~25 J per step


def test_heel_strike_stops_the_leading_contact_point(nominal_gait):
    s = take_step(NOMINAL, nominal_gait.fixed_point)
    x = s.x_hs_plus
    f = (*foot.support(NOMINAL.ra, NOMINAL.rb, x[0]), *foot.support(NOMINAL.ra, NOMINAL.rb, -x[1]))
    Pit, _, gap = model_gen.contact2(x, NOMINAL.vector(), f)
    vP2 = np.asarray(Pit).reshape(2, 4) @ x[4:]
    assert np.max(np.abs(vP2)) < 1e-12                # Pi^T q'+ = 0
    assert abs(float(gap[0])) < 1e-12                  # eq. 14 holds at the strike
    assert np.allclose(s.x_hs_plus[:4], s.x_hs_minus[:4])   # positions are continuous
    assert s.x_hs_minus[1] > 0                         # eq. 15: swing leg ahead
    assert s.impulse_lead[1] > 0                       # the ground pushes the leading foot up


def test_double_stance_keeps_both_contacts_and_toe_off_at_zero_force(nominal_gait):
    p = NOMINAL
    tr = simulate(p, nominal_gait.fixed_point, 2)
    for k in range(2):
        m = (tr.step == k) & (tr.phase == 1)
        x = tr.x[m]
        f = (*foot.support(p.ra, p.rb, x[:, 0]), *foot.support(p.ra, p.rb, -x[:, 1]))
        _, _, gap = model_gen.contact2(x.T, p.vector(), f)
        assert np.max(np.abs(gap)) < 1e-8                                   # s_y (eq. 19)
        # s_x (eq. 18): the leading contact point's material reference does not move
        xc2 = positions(p, x)["c2"][0]
        ref = xc2 - foot.centre_offset(p.ra, p.rb, -x[:, 1])
        assert np.ptp(ref) < 1e-8
        assert np.all(tr.grf_swing[m][:, 1] > 0)                            # leading foot stays loaded
    s = tr.steps[0]
    _, aux, _ = native.evaluate(p.vector(), native.options(), native.PHASE_DSP, s.x_to)
    assert abs(aux[1]) < 1e-6                                               # N1 = 0 at toe-off
    assert aux[3] > 0.5 * p.Mtot * p.g                                      # all the weight on the leading foot


def test_leg_swap_is_the_papers_T():
    from rollover.step import LEG_SWAP
    Tp = np.zeros((8, 8))
    for (i, j), v in {(1, 5): -1, (2, 6): -1, (5, 1): -1, (6, 2): -1, (3, 7): 1, (4, 8): 1, (7, 3): 1, (8, 4): 1}.items():
        Tp[i - 1, j - 1] = v
    perm = [0, 4, 2, 6, 1, 5, 3, 7]          # x_paper[i] = x[perm[i]]
    Pm = np.zeros((8, 8))
    Pm[np.arange(8), perm] = 1
    np.testing.assert_array_equal(LEG_SWAP, Pm.T @ Tp @ Pm)
    np.testing.assert_array_equal(LEG_SWAP @ LEG_SWAP, np.eye(8))
