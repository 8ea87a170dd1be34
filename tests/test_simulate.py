"""`simulate` and its outputs: the time series, the walker topics in a bag, the CLI."""
import math
import subprocess
import sys

import numpy as np
import pytest

from rollover import bags, walker_msgs
from rollover.params import NOMINAL
from rollover.simulate import LEFT, RIGHT, simulate


def test_time_series_is_sampled_at_the_rate_and_legs_alternate(nominal_gait):
    tr = simulate(NOMINAL, nominal_gait.fixed_point, 4, rate_hz=500)
    grid = tr.t[np.isclose(tr.t * 500, np.round(tr.t * 500), atol=1e-6)]
    assert np.allclose(np.diff(np.unique(np.round(grid * 500))), 1)        # no sample missing
    assert np.all(np.diff(tr.t) >= 0)
    assert [e.kind for e in tr.events[:4]] == ["heel_strike", "toe_off", "heel_strike", "toe_off"]
    assert tr.events[0].foot == RIGHT and tr.events[2].foot == LEFT        # the swing foot strikes
    assert set(np.unique(tr.stance_leg)) == {LEFT, RIGHT}
    phys = tr.physical()
    ss = tr.phase == 0
    # in single stance the swing foot carries nothing; the stance foot carries the walker
    swing_is_left = ss & (tr.stance_leg == RIGHT)
    assert np.all(phys["grf_left"][swing_is_left] == 0)
    assert np.all(phys["grf_right"][ss & (tr.stance_leg == LEFT)] == 0)
    assert np.all(tr.grf_stance[:, 1] >= -1e-6)
    # the step lengths of a periodic gait are all the same
    np.testing.assert_allclose(tr.step_lengths, nominal_gait.step_length, atol=1e-8)


def test_simulate_bag_has_the_simulator_topics(tmp_path, nominal_gait):
    out = tmp_path / "sim"
    r = subprocess.run([sys.executable, "-m", "rollover.cli", "simulate", "--steps", "2", "--rate-hz", "200",
                        "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    info = bags.bag_info(out)
    topics = {t["name"]: t for t in info["topics"]}
    for name, type_name in [(walker_msgs.TOPIC_JOINTS, walker_msgs.TYPE_JOINTS),
                            (walker_msgs.TOPIC_GRF[LEFT], walker_msgs.TYPE_WRENCH),
                            (walker_msgs.TOPIC_GRF[RIGHT], walker_msgs.TYPE_WRENCH),
                            (walker_msgs.TOPIC_EVENTS, walker_msgs.TYPE_EVENT),
                            (walker_msgs.TOPIC_ENERGY, walker_msgs.TYPE_ENERGY),
                            (walker_msgs.TOPIC_MARKERS, walker_msgs.TYPE_MARKERS)]:
        assert topics[name]["type"] == type_name
    assert topics[walker_msgs.TOPIC_EVENTS]["count"] == 5          # reset, then HS and TO twice
    js = list(bags.read_messages(out, [walker_msgs.TOPIC_JOINTS]))
    assert js[0].msg["name"] == walker_msgs.JOINT_NAMES
    stamps = [m.stamp_ns for m in js]
    assert stamps == sorted(stamps)
    period = 2 * nominal_gait.step_period
    assert len(js) == pytest.approx(period * 200, abs=6)
    en = [m.msg for m in bags.read_messages(out, [walker_msgs.TOPIC_ENERGY])]
    total = np.array([e["total"] for e in en])
    assert np.ptp(total) < 1e-7                      # energy bookkeeping survives the bag
    # the rosbags reader (what Foxglove and ros2 bag users have) reads it too
    from rosbags.highlevel import AnyReader
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == walker_msgs.TOPIC_JOINTS]
        n = sum(1 for _ in reader.messages(connections=conns))
    assert n == len(js)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_simulate_table_files(tmp_path, suffix):
    out = tmp_path / f"sim{suffix}"
    r = subprocess.run([sys.executable, "-m", "rollover.cli", "simulate", "--steps", "1", "--rate-hz", "100",
                        "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    if suffix == ".csv":
        data = np.loadtxt(out, delimiter=",", skiprows=1)
        header = out.read_text().splitlines()[0].split(",")
    else:
        z = np.load(out, allow_pickle=True)
        data, header = z["data"], list(z["columns"])
    assert header[0] == "t" and "total" in header
    total = data[:, header.index("total")]
    assert np.ptp(total) < 1e-7
    assert math.isclose(data[-1, 0], 1.196, abs_tol=0.01)
