"""Sweeps: the warm-start scheduler, the parallel runner, the sweep bag, and the paper's sec. III claims
on a coarse grid (what our model shows; where it disagrees with the paper the README says so)."""
import math
import subprocess
import sys

import numpy as np
import pytest

from rollover import bags
from rollover.errors import ParameterError, Status
from rollover.gait import find_gait
from rollover.params import NOMINAL
from rollover.sweep import Scheduler, key_of, parse_range, plan, run_sweep

RA = np.linspace(0.05, 0.40, 6)
RB = np.linspace(0.05, 0.40, 6)
SLOPES_DEG = (-1.7, -2.0, -2.2)


@pytest.fixture(scope="module")
def grid():
    res = run_sweep(RA, RB, [math.radians(d) for d in SLOPES_DEG], workers=2)
    return res


def at(res, ra, rb, deg):
    return res[key_of(ra, rb, math.radians(deg))]


def test_parse_range():
    np.testing.assert_allclose(parse_range("0.02:0.40:20"), np.linspace(0.02, 0.4, 20))
    np.testing.assert_allclose(parse_range("0.1,0.2"), [0.1, 0.2])
    for bad in ("0.1:0.2", "a:b:3", "0.1:0.2:0", "nan", ""):
        with pytest.raises(ParameterError):
            parse_range(bad)


def test_scheduler_hands_out_each_point_once_from_a_solved_neighbour():
    tasks = plan(RA[:3], RB[:3], [math.radians(-2)])
    s = Scheduler(tasks)
    seen = []
    first = s.next()
    assert first is not None and first[1] is None          # the seed starts cold (from the nominal gait)
    nominal = find_gait()
    s.complete(first[0].key, nominal.__class__(**{**nominal.__dict__, "params": first[0].params}))
    seen.append(first[0].key)
    while not s.finished:
        item = s.next()
        assert item is not None
        task, start = item
        assert start is not None
        i, j, _ = task.index
        si = [t.index for t in tasks if t.params == start[0]]
        assert si and abs(si[0][0] - i) + abs(si[0][1] - j) == 1   # a grid neighbour
        seen.append(task.key)
        s.complete(task.key, nominal.__class__(**{**nominal.__dict__, "params": task.params}))
    assert sorted(seen) == sorted(t.key for t in tasks)


def test_scheduler_requeues_lost_queries():
    tasks = plan(RA[:2], RB[:2], [math.radians(-2)])
    s = Scheduler(tasks)
    task, _ = s.next()
    s.requeue(task.key)
    again, _ = s.next()
    assert again.key == task.key


def test_parallel_sweep_equals_serial(grid):
    serial = run_sweep(RA[:2], RB[-2:], [math.radians(-2)], workers=1)
    for k, g in serial.items():
        h = grid[k]
        assert g.found == h.found
        if g.found:
            np.testing.assert_allclose(g.fixed_point, h.fixed_point, atol=1e-8)
            assert g.velocity == pytest.approx(h.velocity, abs=1e-8)


def test_every_point_is_answered_with_a_status(grid):
    assert len(grid) == len(RA) * len(RB) * len(SLOPES_DEG)
    for g in grid.values():
        assert isinstance(g.status, Status)
        assert g.found == (g.status == Status.OK)
        if not g.found:
            assert g.message


# --- the paper's claims (sec. III.A, III.C), on the coarse grid ---------------------------------

def test_circular_feet_walk_stably(grid):
    for r in RA:
        g = at(grid, r, r, -2.0)
        assert g.found and g.stable, (r, g.max_abs_eigenvalue)


def test_pointy_feet_walk_stably_and_flattened_feet_are_less_stable(grid):
    pointy = [at(grid, a, b, -2.0) for a in RA for b in RB if b > a]
    flat = [at(grid, a, b, -2.0) for a in RA for b in RB if a > b]
    assert all(g.found and g.stable for g in pointy)
    stable_flat = np.mean([g.stable for g in flat])
    assert stable_flat < np.mean([g.stable for g in pointy])      # flattened feet lose stability
    assert max(g.max_abs_eigenvalue for g in flat if g.found) > 1.0
    # (the typical flattened foot is not less stable: the median |eig| is about the diagonal's;
    #  it is the flattest feet, ra >> rb, that go unstable -- see README, findings)


def test_flatter_feet_walk_faster_and_hit_harder(grid):
    for b in RB[2:]:
        v = [at(grid, a, b, -2.0).velocity for a in RA]
        assert np.all(np.diff(v) > 0), (b, v)
    # impact force level: mean over the grid rises with ra
    f = np.array([[at(grid, a, b, -2.0).peak_grf for b in RB] for a in RA])
    assert np.nanmean(f[-2:]) > np.nanmean(f[:2])


def test_ra_changes_the_gait_more_than_rb(grid):
    v = np.array([[at(grid, a, b, -2.0).velocity for b in RB] for a in RA])
    dv_dra = np.nanmean(np.abs(np.diff(v, axis=0))) / (RA[1] - RA[0])
    dv_drb = np.nanmean(np.abs(np.diff(v, axis=1))) / (RB[1] - RB[0])
    assert dv_dra > dv_drb            # about 2x on this grid (README, findings)


def test_every_stable_gait_has_cot_sin_slope(grid):
    for (ra, rb, a), g in grid.items():
        if g.stable:
            assert g.cot == pytest.approx(math.sin(abs(a)), rel=0.01)


def test_shallower_slope_reaches_the_target_velocity_at_larger_ra(grid):
    """Fig. 7: the vx = 0.6 m/s contour of a lower-COT (shallower) slope lies at larger ra."""
    def contour_ra(deg):
        out = []
        for b in RB:
            v = np.array([at(grid, a, b, deg).velocity for a in RA])
            i = np.where((v[:-1] < 0.6) & (v[1:] >= 0.6))[0]
            if i.size:
                k = i[0]
                out.append(RA[k] + (0.6 - v[k]) * (RA[k + 1] - RA[k]) / (v[k + 1] - v[k]))
        return np.mean(out)
    r = [contour_ra(d) for d in SLOPES_DEG]       # -1.7, -2.0, -2.2
    assert r[0] > r[1] > r[2]


def test_cli_sweep_writes_a_bag_and_resumes(tmp_path):
    out = tmp_path / "s"
    cmd = [sys.executable, "-m", "rollover.cli", "sweep", "--ra", "0.3,0.363", "--rb", "0.363", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = bags.read_gaits(out)
    assert len(rows) == 2
    g = find_gait(NOMINAL)
    row = [x for x in rows if abs(x["ra"] - 0.363) < 1e-12][0]
    assert row["velocity"] == pytest.approx(g.velocity, abs=1e-9)
    np.testing.assert_allclose(row["fixed_point"], g.fixed_point, atol=1e-9)
    assert bags.read_sweep_info(out)[0]["ra_values_m"] == [0.3, 0.363]
    # the same sweep grown by one shape: the two done are skipped, one is added
    cmd[cmd.index("0.3,0.363")] = "0.3,0.33,0.363"
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = bags.read_gaits(out)
    assert sorted(round(x["ra"], 6) for x in rows) == [0.3, 0.33, 0.363]
