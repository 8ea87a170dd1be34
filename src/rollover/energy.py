"""Energy bookkeeping of the walker (paper Fig. 5, eqs. 30-31).

Kinetic T, spring Vs and gravitational Vg energy of states, with Vg from absolute positions (the
rolled distance x_roll enters here, through the elliptic integral). All in J; positions in m.
"""
from __future__ import annotations

import numpy as np

from . import model_gen
from .params import Params
from .step import foot_terms


def energies(params: Params, x: np.ndarray, x0: np.ndarray | float = 0.0) -> dict[str, np.ndarray]:
    """T, Vs, Vg (J) of states x (..., 8) whose stance contact reference is x0 (m).

    Vg = g sum_i m_i (x_i sin a + y_i cos a) (MODEL.md sec. 4), zero at the slope-frame origin."""
    x = np.asarray(x, dtype=float)
    f, X = foot_terms(params, x)
    T, Vg_rel, Vs = model_gen.energies(np.moveaxis(x, -1, 0), params.vector(), f, X)
    # shifting every mass by x0 along the slope adds g Mtot x0 sin a
    Vg = Vg_rel + params.g * params.Mtot * np.sin(params.slope) * np.asarray(x0, dtype=float)
    return {"kinetic": T, "elastic": Vs, "gravitational": Vg}


def cost_of_transport(params: Params, energy_lost: float, distance: float) -> float:
    """COT = E_out / (Mtot g dx), eq. (30)."""
    return energy_lost / (params.Mtot * params.g * distance)
