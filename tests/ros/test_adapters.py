"""The ROS adapters without DDS: message conversion (convert), fast CDR packing (rawmsg) and the
simulator's episode (walker) against the core's message dicts (rollover.walker_msgs)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from rollover import walker_msgs as wm
from rollover.errors import ParameterError, Status
from rollover.gait import failed
from rollover.params import NOMINAL
from rollover.simulate import simulate

from rollover_ros import convert
from rollover_ros.walker import Episode

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")


def test_params_zeros_mean_table_one_and_errors_are_parameter_errors():
    from rollover_interfaces.msg import BipedParams, FootShape
    assert convert.params_from_msg(FootShape(ra=0.3, rb=0.2), BipedParams()) == NOMINAL.replace(ra=0.3, rb=0.2)
    p = convert.params_from_msg(FootShape(ra=0.3, rb=0.2), BipedParams(use_defaults=True, hip_mass=-1.0))
    assert p == NOMINAL.replace(ra=0.3, rb=0.2)
    p = convert.params_from_msg({"ra": 0.0, "rb": 0.0}, {"hip_mass": 70.0, "slope": -0.05})
    assert p.M == 70.0 and p.slope == -0.05 and p.ra == 0.0 and p.m == NOMINAL.m
    back = convert.params_to_msg(p)
    assert not back.use_defaults and back.hip_mass == 70.0 and back.gravity == NOMINAL.g
    for biped, words in [({"hip_mass": math.nan}, "finite"), ({"slope": 0.1}, "downhill"),
                         ({"stiffness": -1.0}, "positive"), ({"gravity": math.inf}, "finite")]:
        with pytest.raises(ParameterError, match=words):
            convert.params_from_msg({"ra": 0.3, "rb": 0.3}, biped)
    with pytest.raises(ParameterError):
        convert.params_from_msg({"ra": -1.0, "rb": 0.3}, {})
    with pytest.raises(ParameterError, match="8 numbers"):
        convert.state_vector([1.0, 2.0])


def test_gait_results_always_have_eight_floats(nominal_gait, monkeypatch):
    monkeypatch.setenv("ROS_PYTHON_CHECK_FIELDS", "1")
    from rollover_interfaces.msg import GaitResult
    for g in (nominal_gait, failed(NOMINAL, Status.FALL, "fell"), failed(NOMINAL, Status.NO_CONVERGENCE, "x", np.ones(8))):
        msg = convert.gait_to_msg(g)
        assert len(msg.fixed_point) == 8 and len(msg.eigenvalues_real) == len(msg.eigenvalues_imag)
        back = deserialize_message(serialize_message(msg), GaitResult)
        assert back.status == int(g.status) and back.found == g.found
    ok = convert.gait_to_msg(nominal_gait)
    np.testing.assert_array_equal(ok.fixed_point, nominal_gait.fixed_point)
    assert ok.stable == nominal_gait.stable and ok.params.hip_mass == NOMINAL.M
    bad = convert.rejected_dict({"ra": math.nan, "rb": 0.3}, None, Status.INVALID_REQUEST, "why")
    msg = convert.fill_result(GaitResult(), bad)
    assert msg.status == GaitResult.STATUS_INVALID_REQUEST and msg.message == "why" and len(msg.fixed_point) == 8


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def test_episode_packs_what_walker_msgs_describes(nominal_gait):
    """Two steps of the node's episode, packed as the node packs them, equal the core's message
    dicts for the same samples (the node drops the core's event samples and measures the
    gravitational energy from the start, as WalkerEnergy.msg says)."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from rollover_ros.rawmsg import split_ns
    from rollover_ros.sim_node import _layouts
    from rollover_ros.walker import marker_points

    p = NOMINAL
    x0 = nominal_gait.fixed_point
    tr = simulate(p, x0, 2, 1000.0)
    ref: dict[tuple[str, int], dict] = {}
    for topic, _, t, m in wm.trajectory_messages(tr, 1000.0, marker_rate_hz=1000.0):
        ref[(topic, _ns(t))] = m      # at a toe-off the next step's first sample wins, as in the node
    ep = Episode(p, x0, 1000.0)
    L = _layouts()
    vg0 = None
    for k in range(2):
        c = ep.next_step()
        assert c.stance == k % 2
        sec, nsec = split_ns(c.t)
        js = L["js"].pack(c.n, sec=sec, nanosec=nsec, position=c.position, velocity=c.velocity, effort=c.effort)
        z = np.zeros((c.n, 1))
        gl = L["wrench"].pack(c.n, sec=sec, nanosec=nsec, wrench=np.hstack([c.grf_left, z, z, z, z]))
        for i in range(0, c.n, 97):
            key = _ns(c.t[i])
            want = ref[(wm.TOPIC_JOINTS, key)]
            got = deserialize_message(js[i], JointState)
            assert list(got.name) == want["name"]
            assert (got.header.stamp.sec, got.header.stamp.nanosec) == (want["header"]["stamp"]["sec"],
                                                                        want["header"]["stamp"]["nanosec"])
            for f in ("position", "velocity", "effort"):
                np.testing.assert_allclose(getattr(got, f), want[f], rtol=1e-12, atol=1e-9, err_msg=f)
            w = deserialize_message(gl[i], WrenchStamped)
            wl = ref[(wm.TOPIC_GRF[0], key)]
            assert w.header.frame_id == wl["header"]["frame_id"] == "slope"
            np.testing.assert_allclose([w.wrench.force.x, w.wrench.force.y], [wl["wrench"]["force"]["x"],
                                                                              wl["wrench"]["force"]["y"]], atol=1e-9)
            we = ref[(wm.TOPIC_ENERGY, key)]
            np.testing.assert_allclose(c.energy[i, [0, 1, 3]], [we["kinetic"], we["elastic"], we["dissipated"]],
                                       rtol=1e-12, atol=1e-9)
            off = we["gravitational"] - c.energy[i, 2]
            vg0 = off if vg0 is None else vg0
            assert off == pytest.approx(vg0, abs=1e-8)
        # markers
        lay, names = L["markers"][c.stance]
        idx = [0, c.n // 2, c.n - 1]
        pts = marker_points(p, c.x[idx], c.x0)
        vals = {}
        for i, (slot, key) in enumerate(names):
            vals[f"m{i}_sec"], vals[f"m{i}_nanosec"] = sec[idx], nsec[idx]
            vals[slot] = pts[key].reshape(len(idx), -1)
        for j, b in zip(idx, lay.pack(len(idx), **vals)):
            got = deserialize_message(b, MarkerArray)
            want = wm.markers(float(c.t[j]), p, c.x[j], c.x0, c.stance)["markers"]
            assert len(got.markers) == len(want)
            for gm, wmk in zip(got.markers, want):
                assert (gm.ns, gm.id, gm.type, gm.header.frame_id) == (wmk["ns"], wmk["id"], wmk["type"], "world")
                assert gm.color.r == pytest.approx(wmk["color"]["r"])
                np.testing.assert_allclose(np.reshape([[q.x, q.y, q.z] for q in gm.points], (-1, 3)),
                                           np.reshape([[q["x"], q["y"], q["z"]] for q in wmk["points"]], (-1, 3)),
                                           atol=1e-12)
                pos = wmk["pose"]["position"]
                np.testing.assert_allclose([gm.pose.position.x, gm.pose.position.y, gm.pose.position.z],
                                           [pos["x"], pos["y"], pos["z"]], atol=1e-12)
        kinds = [(e.kind, e.foot, e.step) for e in c.events]
        assert kinds == [(0, 1 - c.stance, k), (1, c.stance, k)]
