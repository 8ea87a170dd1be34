"""Semielliptical foot geometry and exact rolling without slip (paper eqs. 4-12; MODEL.md sec. 2).

The foot is the lower half of an ellipse with semi-axis ra across the leg (xE) and rb along it
(yE). For a leg angle theta (rad, > 0 when the hip is ahead of the foot) the contact point, the
rolled arc length and the ellipse centre follow in closed form; the arc length is the incomplete
elliptic integral of the second kind (scipy.special.ellipeinc). Everything is vectorised over theta.
Lengths in m. The swing foot uses the same functions at the angle -psi.
"""
from __future__ import annotations

import numpy as np
from scipy import special

ArrayLike = np.ndarray | float


def support(ra: float, rb: float, theta: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """D, D', D'' (eqs. 10-12): centre height D(theta) = sqrt(ra^2 sin^2 + rb^2 cos^2) and its derivatives."""
    th = np.asarray(theta, dtype=float)
    s, c = np.sin(th), np.cos(th)
    D = np.sqrt(ra * ra * s * s + rb * rb * c * c)
    d = ra * ra - rb * rb
    with np.errstate(invalid="ignore", divide="ignore"):
        D1 = np.where(D > 0, d * s * c / np.where(D > 0, D, 1.0), 0.0)
        D2 = np.where(D > 0, (d * np.cos(2 * th) - D1 * D1) / np.where(D > 0, D, 1.0), 0.0)
    return D, D1, D2


def contact_parameter(ra: float, rb: float, theta: ArrayLike) -> np.ndarray:
    """Eccentric anomaly phi_c of the contact point (eq. 6): tan phi_c = -(rb/ra) cot theta, in (-pi, 0)."""
    th = np.asarray(theta, dtype=float)
    return np.arctan2(-rb * np.cos(th), ra * np.sin(th))


def contact_polar_angle(ra: float, rb: float, theta: ArrayLike) -> np.ndarray:
    """Geometric angle phi_e of the contact point (eq. 7): tan phi_e = -(rb/ra)^2 cot theta."""
    th = np.asarray(theta, dtype=float)
    return np.arctan2(-rb * rb * np.cos(th), ra * ra * np.sin(th))


def x_roll(ra: float, rb: float, theta: ArrayLike) -> np.ndarray:
    """Rolled distance of the contact point, m (eq. 8): the ellipse arc from the foot bottom.

    x_roll = ra E(tau | 1 - rb^2/ra^2), tau = atan2(ra sin theta, rb cos theta). ra = 0 rolls nowhere.
    """
    th = np.asarray(theta, dtype=float)
    if ra == 0.0:
        return np.zeros_like(th)
    tau = np.arctan2(ra * np.sin(th), rb * np.cos(th))
    return ra * special.ellipeinc(tau, 1.0 - (rb * rb) / (ra * ra))


def rolling_radius(ra: float, rb: float, theta: ArrayLike) -> np.ndarray:
    """d x_roll / d theta = ra^2 rb^2 / D^3 (eq. 11), the radius of curvature at the contact, m."""
    D, _, _ = support(ra, rb, theta)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(D > 0, (ra * rb) ** 2 / np.where(D > 0, D, 1.0) ** 3, 0.0)


def centre_offset(ra: float, rb: float, theta: ArrayLike) -> np.ndarray:
    """X(theta) = x_C - x0 = x_roll - D'(theta) (eq. 9), m; dX/dtheta = D."""
    _, D1, _ = support(ra, rb, theta)
    return x_roll(ra, rb, theta) - D1


def centre(ra: float, rb: float, theta: ArrayLike, x0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Ellipse centre C = (x0 + X(theta), D(theta)) in the slope frame (eqs. 9-10), m."""
    D, _, _ = support(ra, rb, theta)
    return x0 + centre_offset(ra, rb, theta), D


def contact_point(ra: float, rb: float, theta: ArrayLike, x0: float = 0.0) -> np.ndarray:
    """Ground contact point (x0 + x_roll(theta), 0), m."""
    xr = x_roll(ra, rb, theta)
    return np.stack([x0 + xr, np.zeros_like(xr)])


def outline(ra: float, rb: float, theta: float, x0: float = 0.0, n: int = 64) -> np.ndarray:
    """Points (2, n) of the foot's lower half-ellipse in the slope frame, for drawing."""
    cx, cy = centre(ra, rb, theta, x0)
    phi = np.linspace(-np.pi, 0.0, n)
    xe = np.array([np.cos(theta), -np.sin(theta)])     # across the leg
    ye = np.array([np.sin(theta), np.cos(theta)])      # along the leg
    pts = (ra * np.cos(phi))[None, :] * xe[:, None] + (rb * np.sin(phi))[None, :] * ye[:, None]
    return pts + np.array([[float(cx)], [float(cy)]])
