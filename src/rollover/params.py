"""Biped and foot parameters (paper Table I) and their validation.

All values SI: masses kg, lengths m, stiffness N/m, damping N s/m, slope rad (negative = downhill
in +x). Degrees appear only at the user's edge (`Params.with_slope_deg`, the CLI).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .errors import ParameterError

LEG_REF_FOOT_BOTTOM = "B"   # MODEL.md option B: leg length from the foot bottom (normative)
LEG_REF_CENTRE = "A"        # option A: leg length from the ellipse centre (kept for comparison)


@dataclasses.dataclass(frozen=True)
class Params:
    """One biped on one foot shape on one slope. Defaults are the paper's Table I."""

    M: float = 80.0            # hip (body) mass, kg
    m: float = 1.296           # foot mass, one per leg, kg
    l: float = 0.1485          # height of the foot mass above the foot bottom, along the leg, m
    k: float = 23309.0         # leg spring stiffness, N/m
    b: float = 909.56          # leg damper, N s/m
    Lnat: float = 1.0          # natural leg length, m
    ra: float = 0.363          # ellipse semi-axis across the leg ("foot length"), m
    rb: float = 0.363          # ellipse semi-axis along the leg ("foot height"), m
    slope: float = math.radians(-2.0)   # floor slope a, rad (< 0: downhill)
    g: float = 9.81            # gravity, m/s^2
    leg_ref: str = LEG_REF_FOOT_BOTTOM

    def __post_init__(self) -> None:
        validate(self)

    # --- derived ---
    @property
    def Mtot(self) -> float:
        """Total mass M + 2 m, kg."""
        return self.M + 2.0 * self.m

    @property
    def e(self) -> float:
        """Leg-length reference offset from the ellipse centre, m (option B: rb, option A: 0)."""
        return self.rb if self.leg_ref == LEG_REF_FOOT_BOTTOM else 0.0

    @property
    def slope_deg(self) -> float:
        return math.degrees(self.slope)

    def with_slope_deg(self, deg: float) -> "Params":
        return self.replace(slope=math.radians(deg))

    def replace(self, **changes: Any) -> "Params":
        return dataclasses.replace(self, **changes)

    def vector(self) -> np.ndarray:
        """The parameter vector of the generated model code: (M, m, l, k, b, Lnat, e, g, sin a, cos a, ra, rb)."""
        return np.array([self.M, self.m, self.l, self.k, self.b, self.Lnat, self.e, self.g,
                         math.sin(self.slope), math.cos(self.slope), self.ra, self.rb], dtype=float)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_POSITIVE = ("M", "m", "k", "Lnat", "g")


def validate(p: Params) -> None:
    """Raise ParameterError naming the first parameter that is not physical."""
    for name in ("M", "m", "l", "k", "b", "Lnat", "ra", "rb", "slope", "g"):
        v = getattr(p, name)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ParameterError(f"{name} must be a number, got {v!r}")
        if not math.isfinite(v):
            raise ParameterError(f"{name} must be finite, got {v}")
    for name in _POSITIVE:
        if getattr(p, name) <= 0:
            raise ParameterError(f"{name} must be positive, got {getattr(p, name)}")
    if p.M > 1e5 or p.m > 1e4:
        raise ParameterError(f"masses must be below 1e5 kg (hip) and 1e4 kg (foot), got M={p.M}, m={p.m}")
    if p.k > 1e9:
        raise ParameterError(f"k must be at most 1e9 N/m, got {p.k}")
    if p.b < 0 or p.b > 1e7:
        raise ParameterError(f"b must be in [0, 1e7] N s/m, got {p.b}")
    if p.Lnat > 100:
        raise ParameterError(f"Lnat must be at most 100 m, got {p.Lnat}")
    if p.ra < 0 or p.rb < 0:
        raise ParameterError(f"foot radii must be non-negative, got ra={p.ra}, rb={p.rb}")
    if p.rb == 0 and p.ra > 0:
        raise ParameterError("rb = 0 with ra > 0 is a flat plate: its heel-to-toe transfer is an impact this model does not contain")
    if p.ra > p.Lnat or p.rb > p.Lnat:
        raise ParameterError(f"foot radii must not exceed the leg length {p.Lnat} m, got ra={p.ra}, rb={p.rb}")
    if not 0 <= p.l <= p.Lnat:
        raise ParameterError(f"l must lie on the leg, 0 <= l <= Lnat = {p.Lnat} m, got {p.l}")
    if not p.slope < 0:
        raise ParameterError(f"slope must be downhill (negative), got {math.degrees(p.slope):.6g} deg: a passive walker needs a descent to walk")
    if p.slope <= -math.radians(30):
        raise ParameterError(f"slope must be shallower than -30 deg, got {math.degrees(p.slope):.6g} deg")
    if p.leg_ref not in (LEG_REF_FOOT_BOTTOM, LEG_REF_CENTRE):
        raise ParameterError(f"leg_ref must be 'A' or 'B', got {p.leg_ref!r}")


NOMINAL = Params()
