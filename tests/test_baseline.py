"""The plain scipy baseline (bench/baseline.py) and the core give the same gait (issue 5).

Before any time is compared, both must agree: fixed point within 1e-6, eigenvalue moduli within
1e-4, for the nominal biped and a pointy foot (ra = 0.2, rb = 0.363). The baseline (Radau,
rtol 1e-8, Python RHS) is slow, ~1 s per step map, so it starts from the core's fixed point
plus an offset of 1e-4 and takes chord steps with the core's Jacobian: the fixed point it
returns is decided by its own residual test alone (max|P_baseline(x) - x| < 1e-9), and its
eigenvalues by its own central-difference Jacobian (16 step maps). The two shapes run in two
processes (about 25 s wall on an idle 2-core machine).
"""
from __future__ import annotations

import importlib.util
import pathlib
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from rollover.gait import find_gait
from rollover.params import NOMINAL

BENCH = pathlib.Path(__file__).resolve().parents[1] / "bench" / "baseline.py"
SHAPES = {"nominal": (0.363, 0.363), "ra0.2": (0.2, 0.363)}
OFFSET = 1e-4 * np.array([1.0, -1.0, 0.5, -0.5, 1.0, -1.0, 0.5, -0.5])


def _load_baseline():
    spec = importlib.util.spec_from_file_location("rollover_bench_baseline", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod            # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def _solve_baseline(ra: float, rb: float, guess: np.ndarray, J0: np.ndarray) -> dict:
    b = _load_baseline()
    r = b.find_gait(NOMINAL.replace(ra=ra, rb=rb), guess=guess, eig="central", jacobian0=J0)
    return {"x": r.fixed_point, "eig": r.eigenvalues, "residual": r.residual, "converged": r.converged,
            "iterations": r.iterations, "message": r.message, "step_maps": b.COUNT.steps}


@pytest.fixture(scope="module")
def pairs():
    core = {k: find_gait(NOMINAL.replace(ra=ra, rb=rb)) for k, (ra, rb) in SHAPES.items()}
    for k, g in core.items():
        assert g.found, f"{k}: {g.message}"
    with ProcessPoolExecutor(max_workers=2) as pool:
        fut = {k: pool.submit(_solve_baseline, *SHAPES[k], core[k].fixed_point + OFFSET, core[k].jacobian)
               for k in SHAPES}
        base = {k: f.result() for k, f in fut.items()}
    return {k: (core[k], base[k]) for k in SHAPES}


@pytest.mark.parametrize("shape", list(SHAPES))
def test_baseline_converges_to_the_core_fixed_point(pairs, shape):
    g, b = pairs[shape]
    assert b["converged"], b["message"]
    assert b["residual"] < 1e-9                      # eq. (28) in the baseline's own step map
    dx = np.max(np.abs(b["x"] - g.fixed_point))
    assert dx < 1e-6, f"max|x*_baseline - x*_core| = {dx:.2e}"


@pytest.mark.parametrize("shape", list(SHAPES))
def test_baseline_and_core_eigenvalues_agree(pairs, shape):
    g, b = pairs[shape]
    assert b["converged"], b["message"]
    eb, ec = np.sort(np.abs(b["eig"])), np.sort(np.abs(g.eigenvalues))
    d = np.max(np.abs(eb - ec))
    assert d < 1e-4, (f"max||eig_baseline| - |eig_core|| = {d:.2e}: baseline {np.abs(b['eig'][:3])}, core "
                      f"{np.abs(g.eigenvalues[:3])} (the core's forward-difference h = 1e-6 has a truncation "
                      f"error of ~2e-4 for ra < rb: bench/README.md)")
    # the dominant pair itself, not just its modulus
    top = [z for z in g.eigenvalues if abs(z) > 1e-2]
    for z in top:
        assert np.min(np.abs(b["eig"] - z)) < 1e-4, (z, b["eig"][:4])
