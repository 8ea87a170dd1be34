"""Foot geometry (eqs. 4-12): closed forms, arc length, derivatives, tangency, edge shapes."""
import numpy as np
import pytest
from scipy import integrate

from rollover import foot

SHAPES = [(0.363, 0.363), (0.4, 0.01), (0.01, 0.4), (0.2, 0.363), (0.363, 0.1), (0.05, 0.05), (0.4, 0.4)]
ANGLES = np.linspace(-1.2, 1.2, 13)


def test_circle_reduces_to_eq3():
    r = 0.3
    th = ANGLES
    cx, cy = foot.centre(r, r, th, x0=0.7)
    np.testing.assert_allclose(cx, 0.7 + r * th, atol=1e-15)
    np.testing.assert_allclose(cy, r, atol=1e-15)
    np.testing.assert_allclose(foot.x_roll(r, r, th), r * th, atol=1e-15)
    np.testing.assert_allclose(foot.rolling_radius(r, r, th), r, rtol=1e-14)


@pytest.mark.parametrize("ra,rb", SHAPES)
def test_arc_length_matches_quadrature(ra, rb):
    phic = foot.contact_parameter(ra, rb, ANGLES)
    for th, pc in zip(ANGLES, phic):
        ref, _ = integrate.quad(lambda p: np.hypot(ra * np.sin(p), rb * np.cos(p)), -np.pi / 2, pc,
                                epsabs=1e-14, epsrel=1e-13, limit=200)
        assert foot.x_roll(ra, rb, th) == pytest.approx(ref, abs=1e-12)


@pytest.mark.parametrize("ra,rb", SHAPES)
def test_derivatives_match_finite_differences(ra, rb):
    h = 1e-6
    th = ANGLES
    D, D1, D2 = foot.support(ra, rb, th)
    Dp, _, _ = foot.support(ra, rb, th + h)
    Dm, _, _ = foot.support(ra, rb, th - h)
    np.testing.assert_allclose(D1, (Dp - Dm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(D2, (Dp - 2 * D + Dm) / h**2, atol=2e-3 * max(ra, rb) ** 2 / min(ra, rb))
    # eq. 11: dx_roll/dtheta = rho = ra^2 rb^2 / D^3 and dX/dtheta = D (contact point at rest)
    dxr = (foot.x_roll(ra, rb, th + h) - foot.x_roll(ra, rb, th - h)) / (2 * h)
    np.testing.assert_allclose(dxr, foot.rolling_radius(ra, rb, th), rtol=1e-7)
    dX = (foot.centre_offset(ra, rb, th + h) - foot.centre_offset(ra, rb, th - h)) / (2 * h)
    np.testing.assert_allclose(dX, D, rtol=1e-7, atol=1e-9)
    # the radius of curvature is D + D'' (support-function identity)
    np.testing.assert_allclose(D + D2, foot.rolling_radius(ra, rb, th), rtol=1e-10)


@pytest.mark.parametrize("ra,rb", SHAPES)
def test_contact_point_is_the_tangent_lowest_point(ra, rb):
    for th in ANGLES:
        cx, cy = foot.centre(ra, rb, th)
        pc = foot.contact_parameter(ra, rb, th)
        xe = np.array([np.cos(th), -np.sin(th)])
        ye = np.array([np.sin(th), np.cos(th)])
        point = np.array([cx, cy]) + ra * np.cos(pc) * xe + rb * np.sin(pc) * ye
        tangent = -ra * np.sin(pc) * xe + rb * np.cos(pc) * ye
        assert point[1] == pytest.approx(0.0, abs=1e-14)                       # on the ground
        assert abs(tangent[1]) <= 1e-13 * np.linalg.norm(tangent)               # tangent is horizontal (eq. 6)
        assert point[0] == pytest.approx(foot.contact_point(ra, rb, th)[0], abs=1e-12)   # rolled without slip
        assert foot.outline(ra, rb, th, n=2001)[1].min() >= -1e-9              # nothing below the ground
        # eq. 7: polar angle of the contact point
        assert foot.contact_polar_angle(ra, rb, th) == pytest.approx(
            np.arctan2(rb * np.sin(pc), ra * np.cos(pc)), abs=1e-12)


def test_point_and_zero_length_feet_do_not_divide_by_zero():
    with np.errstate(all="raise"):
        D, D1, D2 = foot.support(0.0, 0.0, ANGLES)
        assert np.all(D == 0) and np.all(D1 == 0) and np.all(D2 == 0)
        assert np.all(foot.x_roll(0.0, 0.0, ANGLES) == 0)
        assert np.all(foot.rolling_radius(0.0, 0.0, ANGLES) == 0)
        assert np.all(foot.x_roll(0.0, 0.3, ANGLES) == 0)
        cx, cy = foot.centre(0.0, 0.3, ANGLES)
        np.testing.assert_allclose(cy, 0.3 * np.cos(ANGLES), atol=1e-15)     # ra = 0: a pivoting stick
    for ra in (0.01, 0.4):
        for rb in (0.01, 0.4):
            for f in (foot.support(ra, rb, ANGLES) + (foot.x_roll(ra, rb, ANGLES), foot.rolling_radius(ra, rb, ANGLES))):
                assert np.all(np.isfinite(f))
