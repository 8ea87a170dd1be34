"""Gaits (eqs. 24-31): the nominal fixed point, stability, COT, trends, failure reasons, bad input."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from rollover.errors import ParameterError, Status
from rollover.gait import find_gait, nominal_gait as nominal_solve, solve
from rollover.params import NOMINAL, Params
from rollover.simulate import simulate
from rollover.step import LEG_SWAP, step_map, take_step


def test_nominal_gait_is_a_stable_fixed_point(nominal_gait):
    g = nominal_gait
    assert g.found and g.stable
    assert g.residual < 1e-8
    x_next, st = step_map(NOMINAL, g.fixed_point)
    assert st == Status.OK
    assert np.max(np.abs(x_next - g.fixed_point)) < 1e-8
    assert np.all(np.abs(g.eigenvalues) < 1)
    # P maps onto a 4-dimensional manifold: four eigenvalues vanish (MODEL.md sec. 6)
    assert np.sum(np.abs(g.eigenvalues) < 1e-5) >= 4


def test_nominal_gait_matches_the_independent_reference(nominal_gait):
    """MODEL.md's check value from an independent implementation (option B, Table I, -2 deg)."""
    g = nominal_gait
    assert g.velocity == pytest.approx(0.754, abs=1e-3)
    assert g.step_length == pytest.approx(0.902, abs=1e-3)
    assert g.step_period == pytest.approx(1.196, abs=1e-3)
    assert g.max_abs_eigenvalue == pytest.approx(0.425, abs=1e-3)
    top = g.eigenvalues[:2]
    assert abs(top[0].imag) > 0.1 and top[0] == pytest.approx(np.conj(top[1]))   # a complex pair


def test_cot_equals_sin_slope_on_the_fixed_point(nominal_gait):
    assert nominal_gait.cot == pytest.approx(math.sin(math.radians(2.0)), rel=1e-9)   # eq. 31


def test_cot_converges_to_sin_slope_from_a_perturbed_start(nominal_gait):
    x0 = nominal_gait.fixed_point + np.array([0.01, 0.01, 0, 0, 0.02, -0.02, 0, 0])
    tr = simulate(NOMINAL, x0, 30, rate_hz=100)
    assert tr.status == Status.OK and len(tr.steps) == 30
    cot = tr.cot_by_step()
    target = math.sin(math.radians(2.0))
    assert abs(cot[-1] - target) < 0.01 * target
    assert abs(cot[0] - target) > abs(cot[-1] - target)      # it converges, it does not start there
    # and the state returns to the fixed point (stable gait)
    assert np.max(np.abs(tr.steps[-1].x_next - nominal_gait.fixed_point)) < 1e-6


def test_fixed_point_is_periodic_under_the_leg_swap(nominal_gait):
    s = take_step(NOMINAL, nominal_gait.fixed_point)
    np.testing.assert_allclose(LEG_SWAP @ s.x_to, s.x_next, atol=0)
    assert s.t_hs < s.t_to


def test_velocity_rises_with_ra_at_fixed_rb(nominal_gait):
    vs = []
    g = nominal_gait
    for ra in (0.30, 0.33, 0.363, 0.39):
        g = find_gait(NOMINAL.replace(ra=ra), guess=g.fixed_point)
        assert g.found, g.message
        vs.append(g.velocity)
    assert np.all(np.diff(vs) > 0)


def test_cold_start_by_continuation_for_a_distant_foot():
    g = find_gait(NOMINAL.replace(ra=0.1, rb=0.3))
    assert g.found and g.residual < 1e-9
    assert g.cot == pytest.approx(math.sin(math.radians(2.0)), rel=1e-6)


def test_option_a_is_a_working_switch():
    p = NOMINAL.replace(leg_ref="A")
    g = find_gait(p)
    assert g.found and g.stable, g.message
    assert g.params.e == 0.0
    assert g.cot == pytest.approx(math.sin(math.radians(2.0)), rel=1e-6)
    # option A's hip stands rb higher: a longer effective leg walks differently from option B
    assert abs(g.velocity - nominal_solve().velocity) > 1e-3


def test_failure_reasons_are_named():
    # a guess far from any gait on a stiff-free walker fails with a reason, not an exception
    g = solve(NOMINAL, np.array([0.3, 0.3, 0.9, 0.9, -2.0, 2.0, 0, 0]), max_iter=3)
    assert not g.found and g.status != Status.OK and g.message
    s = take_step(NOMINAL, np.array([0.0, -0.2, 1.0, 1.0, -3.0, 0.0, 0.0, 0.0]))   # falling backwards
    assert s.status in (Status.FALL, Status.NO_HEEL_STRIKE, Status.SWING_FELL_BACK, Status.FLIGHT)
    g = find_gait(NOMINAL, guess=[float("nan")] * 8)
    assert g.status == Status.INVALID_REQUEST


@pytest.mark.parametrize("change,word", [
    ({"ra": -0.1}, "non-negative"), ({"rb": float("nan")}, "finite"), ({"slope": 0.0}, "downhill"),
    ({"slope": 0.05}, "downhill"), ({"M": 0.0}, "positive"), ({"m": -1.0}, "positive"), ({"k": float("inf")}, "finite"),
    ({"rb": 0.0}, "flat plate"), ({"ra": 2.0}, "leg length"), ({"b": -1.0}, "b must"), ({"l": 1.5}, "on the leg"),
    ({"leg_ref": "C"}, "leg_ref"), ({"M": "80"}, "number"),
])
def test_bad_parameters_are_rejected_with_a_reason(change, word):
    with pytest.raises(ParameterError, match=word):
        Params(**change)


def test_point_foot_is_allowed():
    p = Params(ra=0.0, rb=0.0)
    s = take_step(p, np.array([-0.35, -0.40, 0.97, 0.985, 0.9, -0.9, 0.0, 0.0]))
    assert s.status in set(Status)          # runs through the explicit branch, no NaN crash
    assert np.all(np.isfinite(s.x_hs_minus))


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "rollover.cli", *args], capture_output=True, text=True, timeout=120)


def test_cli_gait_json(nominal_gait):
    r = run_cli("gait", "--ra", "0.363", "--rb", "0.363", "--slope-deg", "-2", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("found", "stable", "eigenvalues", "max_abs_eigenvalue", "fixed_point", "velocity_mps",
                "step_length_m", "step_period_s", "cot", "peak_grf_n", "iterations", "residual"):
        assert key in d
    assert d["found"] and d["stable"] and len(d["fixed_point"]) == 8
    assert d["velocity_mps"] == pytest.approx(nominal_gait.velocity, rel=1e-9)
    assert all(len(z) == 2 for z in d["eigenvalues"])


@pytest.mark.parametrize("args", [["--ra", "-0.1"], ["--rb", "abc"], ["--ra", "nan"], ["--slope-deg", "2"],
                                  ["--slope-deg", "0"], ["--M", "-80"], ["--k", "inf"], ["--m", "0"], ["--nonsense"]])
def test_cli_bad_input_exits_2_with_one_line(args):
    r = run_cli("gait", *args)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rollover: error:")
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("ra,rb", [(0.01, 0.01), (0.4, 0.01), (0.01, 0.4), (0.4, 0.4), (0.2, 0.05), (0.35, 0.05)])
def test_cold_start_reaches_the_corners_of_the_paper_sweep(ra, rb):
    from rollover import gait as gaitmod
    saved = list(gaitmod._ATLAS)
    gaitmod._ATLAS.clear()                 # nothing solved before but the nominal gait
    try:
        g = find_gait(NOMINAL.replace(ra=ra, rb=rb))
    finally:
        gaitmod._ATLAS[:] = saved
    assert g.found, g.message
    assert g.residual < 1e-9
    assert g.cot == pytest.approx(math.sin(math.radians(2.0)), rel=1e-6)


def test_ground_force_balances_weight_over_a_periodic_step(nominal_gait):
    """Momentum is periodic: the mean ground force over a step plus the heel-strike impulse per
    step equals the total weight, in both slope components (x: sin a, y: cos a)."""
    tr = simulate(NOMINAL, nominal_gait.fixed_point, 1, rate_hz=20000)
    F = tr.grf_stance + tr.grf_swing
    t = tr.t
    keep = np.concatenate([[True], np.diff(t) > 0])          # one sample per instant
    impulse = np.trapezoid(F[keep], t[keep], axis=0)
    s = tr.steps[0]
    impulse += s.impulse_lead + s.impulse_trail
    weight = NOMINAL.Mtot * NOMINAL.g * np.array([math.sin(NOMINAL.slope), math.cos(NOMINAL.slope)])
    np.testing.assert_allclose(impulse / s.t_to, weight, rtol=0, atol=1e-4 * NOMINAL.Mtot * NOMINAL.g)
