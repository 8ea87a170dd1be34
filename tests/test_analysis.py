"""rollover.analysis and rollover.animate on small generated bags (a 4x4 sweep on three slopes,
a few simulated steps). These check the plumbing and the arithmetic, not the paper's claims."""
import json
import math
import struct

import numpy as np
import pytest

from rollover.analysis import (
    CSV_COLUMNS,
    analyze,
    energy_series,
    gait_table,
    read_csv,
    sim_steps,
    write_csv,
)
from rollover.animate import animate, load_frames
from rollover.bags import GAIT_TOPIC, GAIT_TYPE, BagWriter, read_gaits
from rollover.gait import find_gait
from rollover.params import NOMINAL
from rollover.records import gait_result
from rollover.simbag import SIM_INFO_TOPIC, write_trajectory
from rollover.simulate import simulate
from rollover.sweep import run_sweep
from rollover.walker_msgs import trajectory_messages

SLOPES_DEG = (-1.7, -2.0, -2.2)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="session")
def sweep_bag(tmp_path_factory):
    grid = np.linspace(0.02, 0.40, 4)
    results = run_sweep(grid, grid, [math.radians(s) for s in SLOPES_DEG], workers=2)
    path = tmp_path_factory.mktemp("sweep") / "sweep"
    with BagWriter(path, metadata={"test": "analysis"}, sync_every_s=1.0) as w:
        for i, (_, g) in enumerate(sorted(results.items())):
            stamp = (i + 1) * 1000
            w.write(GAIT_TOPIC, GAIT_TYPE, gait_result(g, stamp), stamp)
    return path


@pytest.fixture(scope="session")
def sim(tmp_path_factory):
    """A perturbed nominal walk of 4 steps at 250 Hz, as a bag, with its Trajectory."""
    g = find_gait(NOMINAL)
    tr = simulate(g.params, g.fixed_point + 0.01 * np.array([1, 1, 0, 0, 1, 1, 0, 0.0]), 4, rate_hz=250.0)
    path = write_trajectory(tr, tmp_path_factory.mktemp("sim") / "walk", rate_hz=250.0)
    return path, tr


@pytest.fixture(scope="session")
def analysed(sweep_bag, sim, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    return out, analyze([sweep_bag, sim[0]], out, velocity=0.6)


def _is_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    width, height = struct.unpack(">II", data[16:24])
    assert width > 300 and height > 300, (path, width, height)
    assert len(data) > 10_000, path


def _same(a, b):
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def test_figures_are_png(analysed):
    out, res = analysed
    names = sorted(p.split("/")[-1] for p in res["pngs"])
    assert names == sorted(["fig4_m1_7deg.png", "fig4_m2deg.png", "fig4_m2_2deg.png", "fig7.png",
                            "fig5_energy.png", "fig6_cot.png"])
    for p in res["pngs"]:
        _is_png(out / p.split("/")[-1])


def test_summary_keys(analysed):
    out, res = analysed
    s = res["summary"]
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(s))
    assert [round(x["slope_deg"], 9) for x in s["slopes"]] == [-2.2, -2.0, -1.7]
    for x in s["slopes"]:
        for region in ("diagonal", "pointy_rb_gt_ra", "flat_ra_gt_rb"):
            assert region in x["stability"]
            assert 0.0 <= x["stability"][region]["fraction_stable"] <= 1.0
        assert x["stability"]["diagonal"]["n"] == 4
        for q in ("velocity", "peak_grf_normalized"):
            for k in ("spearman_ra", "spearman_rb", "mean_d_dra", "mean_d_drb", "ra_over_rb_sensitivity"):
                assert k in x["trends"][q]
        assert x["cot"]["sin_abs_slope"] == pytest.approx(abs(math.sin(math.radians(x["slope_deg"]))))
        assert "max_rel_dev_stable" in x["cot"]
        assert x["n_points"] == 16
    f7 = s["fig7"]
    assert f7["velocity"] == 0.6
    assert "shallower_has_larger_mean_ra" in f7
    (sim_s,) = s["simulations"].values()
    for k in ("cot_cumulative", "cot_step", "impact_losses_J", "sin_abs_slope", "total_energy_variation_J"):
        assert k in sim_s


def test_fig7_labels_are_sin_slope(analysed):
    _, res = analysed
    slopes = res["summary"]["fig7"]["slopes"]
    assert len(slopes) == 3
    for c in slopes:
        assert c["cot_label"].startswith("COT=")
        value = float(c["cot_label"].removeprefix("COT="))
        assert value == pytest.approx(abs(math.sin(math.radians(c["slope_deg"]))), abs=6e-5)
        assert c["has_contour"] in (True, False)


def test_csv_round_trip(analysed, sweep_bag):
    out, res = analysed
    rows = read_csv(out / "gaits.csv")
    gaits = sorted(read_gaits(sweep_bag), key=lambda r: (r["slope"], r["ra"], r["rb"]))
    assert len(rows) == len(gaits) == 48
    with open(out / "gaits.csv") as f:
        assert f.readline().strip().split(",") == CSV_COLUMNS
    pairs = {"ra_m": "ra", "rb_m": "rb", "found": "found", "stable": "stable", "status_name": "status_name",
             "velocity_mps": "velocity", "step_length_m": "step_length", "step_period_s": "step_period",
             "cot": "cot", "peak_grf_n": "peak_grf", "peak_grf_bw": "peak_grf_normalized",
             "required_friction": "required_friction", "max_abs_eigenvalue": "max_abs_eigenvalue",
             "iterations": "iterations", "residual": "residual", "message": "message"}
    for row, g in zip(rows, gaits, strict=True):
        for col, key in pairs.items():
            assert _same(row[col], g[key]), (col, row[col], g[key])
        assert row["slope_deg"] == pytest.approx(math.degrees(g["slope"]), abs=1e-12)
        assert row["sin_abs_slope"] == pytest.approx(abs(math.sin(g["slope"])), rel=1e-15)


def test_gait_table_last_wins(sweep_bag, tmp_path):
    first = read_gaits(sweep_bag)
    target = first[5]
    later = dict(target, velocity=12.5, header_stamp_ns=None)
    bag2 = tmp_path / "redo"
    with BagWriter(bag2, sync_every_s=1.0) as w:
        w.write_gait(dict(later, velocity=11.0), 1)   # within one bag the later message wins too
        w.write_gait(later, 2)
    table = gait_table([sweep_bag, bag2])
    assert len(table["rows"]) == len(first)
    hit = [r for r in table["rows"] if (r["ra"], r["rb"], r["slope"]) == (target["ra"], target["rb"], target["slope"])]
    assert len(hit) == 1 and hit[0]["velocity"] == 12.5
    assert np.all(np.diff(table["slope"]) >= 0)
    assert table["velocity"].dtype == float and table["found"].dtype == bool
    # the CSV of a table with missing values reads back as NaN
    path = write_csv({"rows": [dict(hit[0], velocity=math.nan)]}, tmp_path / "one.csv")
    assert math.isnan(read_csv(path)[0]["velocity_mps"])


def test_sim_numbers_match_trajectory(sim):
    path, tr = sim
    series = energy_series(path)
    steps = sim_steps(series)
    np.testing.assert_allclose(steps["cot_cumulative"], tr.cot_by_step(), rtol=1e-7)  # stamps are ns
    true_impacts = [s.impact_loss for s in tr.steps]
    np.testing.assert_allclose(series["impact_losses"], true_impacts, rtol=2e-3)
    # without the impacts, the sum drops at each heel strike by that step's impact loss
    drop = series["total"][-1] - (series["mechanical"][-1] + series["damper"][-1])
    assert drop == pytest.approx(sum(true_impacts), rel=2e-3)


def test_analyze_rejects_other_bags(tmp_path):
    path = tmp_path / "other"
    with BagWriter(path, sync_every_s=1.0) as w:
        w.write("/chatter", "std_msgs/msg/String", {"data": "hello"}, 1)
    with pytest.raises(ValueError):
        analyze([path], tmp_path / "out")
    with pytest.raises(ValueError):
        analyze([path], tmp_path / "out", velocity=-1.0)


def test_animate_gif(sim, tmp_path):
    from PIL import Image
    out = animate(sim[0], tmp_path / "walk.gif", fps=12, max_frames=24)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames > 10
        assert im.size[0] >= 400
    with pytest.raises(ValueError):
        animate(sim[0], tmp_path / "walk.avi")


def test_frames_from_joint_states_match_markers(sim, tmp_path):
    """A bag without markers is drawn from joint states: the same poses as the markers."""
    path, tr = sim
    bare = tmp_path / "bare"
    info = {"params": tr.params.as_dict(), "step_lengths_m": tr.step_lengths}
    with BagWriter(bare, sync_every_s=1.0) as w:
        w.write(SIM_INFO_TOPIC, "std_msgs/msg/String", {"data": json.dumps(info)}, 0)
        for topic, type_name, t, msg in trajectory_messages(tr, 250.0, marker_rate_hz=0):
            if topic in ("/walker/joint_states", "/walker/events"):
                w.write(topic, type_name, msg, int(round(t * 1e9)))
    marked, _, _ = load_frames(path)
    rebuilt, _, _ = load_frames(bare)
    times = np.array([f["t"] for f in rebuilt])
    for f in marked[::5]:
        g = rebuilt[int(np.argmin(np.abs(times - f["t"])))]
        assert g["t"] == pytest.approx(f["t"], abs=1e-9)
        for a, b in zip(f["legs"] + f["feet"], g["legs"] + g["feet"], strict=True):
            np.testing.assert_allclose(a, b, atol=1e-9)
