"""rollover_gait_server in its own process, called from this one: the numbers are the core's,
bad requests get STATUS_INVALID_REQUEST and a reason, and the server answers right after."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rollover.gait import find_gait
from rollover.params import NOMINAL
from rollover.records import gait_result

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

SCALARS = ("max_abs_eigenvalue", "velocity", "step_length", "step_period", "cot", "peak_grf",
           "peak_grf_normalized", "required_friction", "residual")


def _request(ra=NOMINAL.ra, rb=NOMINAL.rb, guess=None, **params):
    from rollover_interfaces.msg import FootShape
    from rollover_interfaces.srv import FindGait
    req = FindGait.Request(foot=FootShape(ra=float(ra), rb=float(rb)))
    for k, v in params.items():
        setattr(req.params, k, v)
    if guess is not None:
        req.use_guess = True
        req.initial_guess = np.asarray(guess, dtype=float)
    return req


def assert_matches_core(res, gait, atol=1e-9):
    want = gait_result(gait)
    assert res.status == want["status"] and res.found == want["found"] and res.stable == want["stable"]
    assert res.iterations == want["iterations"] and res.message == want["message"]
    np.testing.assert_allclose(res.fixed_point, want["fixed_point"], rtol=0, atol=atol)
    np.testing.assert_allclose(res.eigenvalues_real, want["eigenvalues_real"], rtol=0, atol=atol)
    np.testing.assert_allclose(res.eigenvalues_imag, want["eigenvalues_imag"], rtol=0, atol=atol)
    for name in SCALARS:
        np.testing.assert_allclose(getattr(res, name), want[name], rtol=atol, atol=atol, err_msg=name)
    assert res.foot.ra == want["foot"]["ra"] and res.foot.rb == want["foot"]["rb"]
    for k, v in want["params"].items():
        assert getattr(res.params, k) == v, k


def test_find_gait_matches_core_and_survives_bad_requests(procs, ros):
    from rollover_interfaces.msg import GaitResult
    from rollover_interfaces.srv import FindGait
    procs.module("gait", "rollover_ros.gait_server", "--index", "3")
    cli = ros.node.create_client(FindGait, "/rollover/gait_3/find_gait")
    ros.spin_until(cli.service_is_ready, 30, "/rollover/gait_3/find_gait")

    def call(req, timeout=60):
        return ros.result(cli.call_async(req), timeout).result

    nominal = find_gait(NOMINAL)
    assert nominal.found
    first = call(_request())                       # all-zero BipedParams = Table I
    assert_matches_core(first, nominal)
    assert first.params.hip_mass == NOMINAL.M and not first.params.use_defaults
    assert first.header.stamp.sec > 0

    # a warm start from a guess is Newton from it, deterministic: the same numbers as the core
    p = NOMINAL.replace(ra=0.3, rb=0.25)
    warm = call(_request(0.3, 0.25, guess=nominal.fixed_point, use_defaults=True))
    assert_matches_core(warm, find_gait(p, guess=nominal.fixed_point))

    nan, inf = math.nan, math.inf
    bad = [
        (_request(ra=nan), "ra must be finite"),
        (_request(rb=inf), "rb must be finite"),
        (_request(ra=-0.1), "non-negative"),
        (_request(ra=1.5), "leg length"),
        (_request(slope=0.05), "downhill"),
        (_request(slope=-1.0), "30 deg"),
        (_request(hip_mass=-80.0), "M must be positive"),
        (_request(hip_mass=1e300), "masses"),
        (_request(foot_mass=nan), "m must be finite"),
        (_request(stiffness=-1.0), "k must be positive"),
        (_request(damping=-5.0), "b must be"),
        (_request(natural_leg_length=inf), "Lnat must be finite"),
        (_request(gravity=-9.81), "g must be positive"),
        (_request(guess=[nan] * 8), "initial_guess"),
        (_request(guess=[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, inf, 0.0]), "initial_guess"),
    ]
    neg_tol = _request()
    neg_tol.tolerance = -1e-9
    bad.append((neg_tol, "tolerance"))
    nan_tol = _request()
    nan_tol.tolerance = nan
    bad.append((nan_tol, "tolerance"))
    big_tol = _request()
    big_tol.tolerance = 1.0
    bad.append((big_tol, "tolerance"))
    for req, words in bad:
        res = call(req)
        assert res.status == GaitResult.STATUS_INVALID_REQUEST, (words, res.status, res.message)
        assert not res.found and not res.stable and words in res.message, (words, res.message)
        assert len(res.fixed_point) == 8 and len(res.eigenvalues_real) == 0

    # clamped effort is noted, not refused
    clamp = _request()
    clamp.max_iterations = 10**9
    clamp.tolerance = 1e-30
    res = call(clamp)
    assert res.status == GaitResult.STATUS_OK and "clamped" in res.message and "raised" in res.message

    # and a good request right after gets the same answer as the first
    again = call(_request())
    assert_matches_core(again, nominal)
    assert procs.procs[0][1].poll() is None, "the server died"
