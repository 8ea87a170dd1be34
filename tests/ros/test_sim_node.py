"""rollover_sim in its own process, a subscriber in another (tests/ros/probe.py): the joint
states come at the configured rate, every message arrives, stamps increase, ground forces are
never pulling and balance the weight over whole steps; services, parameters and a fall."""
from __future__ import annotations

import math
import pickle
import time

import numpy as np
import pytest

from rosutil import PY, ROOT

from rollover.params import NOMINAL

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

RATE = 1000.0
STEPS = 12
TOPICS = {
    "/walker/joint_states": "sensor_msgs/msg/JointState",
    "/walker/grf/left": "geometry_msgs/msg/WrenchStamped",
    "/walker/grf/right": "geometry_msgs/msg/WrenchStamped",
    "/walker/energy": "rollover_interfaces/msg/WalkerEnergy",
    "/walker/events": "rollover_interfaces/msg/GaitEvent",
    "/walker/markers": "visualization_msgs/msg/MarkerArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _decode(rec, topic, type_name):
    from rclpy.serialization import deserialize_message
    from probe import msg_class
    cls = msg_class(type_name)
    return [deserialize_message(b, cls) for _, b in rec[topic]]


@pytest.fixture
def recording(procs, tmp_path):
    """Walk STEPS steps at real_time_factor 0 with a probe subscribed to every topic."""
    out = tmp_path / "rec.pkl"
    probe = procs.start("probe", [PY, str(ROOT / "tests/ros/probe.py"), "--out", str(out), "--idle", "3",
                                  "--max-time", "90", *sum((["--topic", f"{k}={v}"] for k, v in TOPICS.items()), [])])
    sim = procs.module("sim", "rollover_ros.sim_node", "--ros-args", "-p", "real_time_factor:=0.0",
                       "-p", f"steps:={STEPS}", "-p", "wait_for_subscribers:=1", "-p", f"rate_hz:={RATE}")
    try:
        probe.wait(timeout=100)
    except Exception:  # noqa: BLE001
        pytest.fail("the probe did not finish:\n" + procs.dump())
    assert probe.returncode == 0, procs.dump()
    assert sim.poll() is None, "the simulator died:\n" + procs.dump()
    with open(out, "rb") as f:
        return pickle.load(f)


def test_joint_states_rate_forces_and_events(recording):
    rec = recording
    js = _decode(rec, "/walker/joint_states", TOPICS["/walker/joint_states"])
    left = _decode(rec, "/walker/grf/left", TOPICS["/walker/grf/left"])
    right = _decode(rec, "/walker/grf/right", TOPICS["/walker/grf/right"])
    energy = _decode(rec, "/walker/energy", TOPICS["/walker/energy"])
    events = _decode(rec, "/walker/events", TOPICS["/walker/events"])
    n = len(js)
    assert n > STEPS * 1000, f"only {n} joint states"
    assert len(left) == len(right) == len(energy) == n

    t = np.array([_t(m.header.stamp) for m in js])
    # stamps strictly increasing, one sample period apart (the grid restarts at each step start,
    # so the interval across a toe-off is between 0.5 and 1.5 periods): nothing was lost
    dt = np.diff(t)
    assert np.all(dt > 0)
    assert dt.min() >= 0.5 / RATE - 1e-9 and dt.max() <= 1.5 / RATE + 1e-9, (dt.min(), dt.max())
    assert t[0] == 0.0
    # count per simulated second within 1% of the rate, over every whole second
    counts = np.bincount(np.floor(t).astype(int))[: int(math.floor(t[-1]))]
    assert len(counts) >= 10
    assert np.all(np.abs(counts - RATE) <= 0.01 * RATE), counts

    assert all(list(m.name) == ["left_hip", "right_hip", "left_leg", "right_leg"] for m in js[:10])
    pos = np.array([m.position for m in js])
    eff = np.array([m.effort for m in js])
    assert pos.shape == (n, 4) and np.all(eff[:, :2] == 0.0)
    assert np.all((pos[:, 2:] > 0.5) & (pos[:, 2:] < 1.1))           # leg lengths, m
    # leg effort is the spring-damper force k (Lnat - L) - b L'
    vel = np.array([m.velocity for m in js])
    np.testing.assert_allclose(eff[:, 2], NOMINAL.k * (NOMINAL.Lnat - pos[:, 2]) - NOMINAL.b * vel[:, 2], atol=1e-6)

    # ground forces: same stamps, slope frame, normal force never negative, zero in the air
    for w in (left, right):
        assert all(m.header.frame_id == "slope" for m in w)
        np.testing.assert_array_equal([_t(m.header.stamp) for m in w], t)
    FL = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in left])
    FR = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in right])
    assert FL[:, 1].min() >= 0.0 and FR[:, 1].min() >= 0.0
    air_l, air_r = FL[:, 1] == 0.0, FR[:, 1] == 0.0
    assert np.all(FL[air_l] == 0.0) and np.all(FR[air_r] == 0.0)
    assert not np.any(air_l & air_r)                                    # always a foot on the ground
    assert air_l.any() and air_r.any()                                  # and each foot swings

    # events: RESET, then per step a heel strike of the swing foot and a toe-off of the stance foot
    kinds = [m.event for m in events]
    assert kinds[0] == 3 and len(events) == 1 + 2 * STEPS, kinds
    assert kinds[1:] == [0, 1] * STEPS
    for k in range(STEPS):
        hs, to = events[1 + 2 * k], events[2 + 2 * k]
        stance = 0 if k % 2 == 0 else 1
        assert to.foot == stance and hs.foot == 1 - stance and hs.step_index == to.step_index == k
        assert hs.time < to.time and _t(to.header.stamp) == pytest.approx(to.time, abs=1e-9)

    # the mean ground force over whole steps (toe-off to toe-off) balances the weight
    to_times = [e.time for e in events if e.event == 1]
    sel = (t > to_times[0]) & (t <= to_times[-1])
    F = (FL + FR)[sel].mean(axis=0)
    W = NOMINAL.Mtot * NOMINAL.g
    assert abs(np.hypot(F[0], F[1]) - W) <= 0.02 * W, (F, W)
    assert abs(F[1] - W * math.cos(NOMINAL.slope)) <= 0.02 * W
    assert abs(F[0] - W * math.sin(NOMINAL.slope)) <= 0.02 * W          # along the slope: -W sin|a|

    # energy: total constant within each step (jumps only at heel strike)
    E = np.array([[m.kinetic, m.elastic, m.gravitational, m.dissipated, m.total] for m in energy])
    np.testing.assert_allclose(E[:, :4].sum(axis=1), E[:, 4], atol=1e-9)
    assert E[0, 2] == pytest.approx(0.0, abs=1e-9) and E[-1, 2] < 0 and np.all(np.diff(E[:, 3]) >= -1e-9)
    assert np.ptp(E[:, 4]) < 1e-6 * abs(E[0, 4]) + 1e-6

    # markers in 'world' and /clock in simulated time
    markers = _decode(rec, "/walker/markers", TOPICS["/walker/markers"])
    assert len(markers) >= 30 and all(mk.header.frame_id == "world" for mk in markers[0].markers)
    clock = np.array([_t(m.clock) for m in _decode(rec, "/clock", TOPICS["/clock"])])
    assert len(clock) >= 100 and np.all(np.diff(clock) > 0) and clock[-1] <= t[-1]


def _set_params(ros, node_name, **values):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    cli = ros.node.create_client(SetParameters, f"/{node_name}/set_parameters")
    ros.spin_until(cli.service_is_ready, 20, "the parameter service")
    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return ros.result(cli.call_async(req), 20).results


def test_services_parameters_and_fall(procs, ros):
    from rollover_interfaces.msg import GaitEvent
    from std_srvs.srv import SetBool, Trigger
    events: list = []
    ros.node.create_subscription(GaitEvent, "/walker/events", events.append, 100)
    procs.module("sim", "rollover_ros.sim_node", "--ros-args", "-p", "real_time_factor:=2.0",
                 "-p", "marker_rate_hz:=0.0")
    pause = ros.node.create_client(SetBool, "/rollover_sim/pause")
    reset = ros.node.create_client(Trigger, "/rollover_sim/reset")
    ros.spin_until(lambda: pause.service_is_ready() and reset.service_is_ready(), 30, "the services")
    ros.spin_until(lambda: any(e.event == GaitEvent.HEEL_STRIKE for e in events), 20, "a heel strike")

    # invalid values are rejected with the reason, and the old value stays
    for name, value, words in [("ra", -0.1, "non-negative"), ("slope_deg", 1.0, "downhill"),
                               ("hip_mass", float("nan"), "finite"), ("rate_hz", 0.0, "rate_hz"),
                               ("initial_state", [1.0, 2.0], "8 numbers"), ("steps", -1, "steps"),
                               ("real_time_factor", -1.0, "real_time_factor"), ("ra", "big", "number")]:
        (r,) = _set_params(ros, "rollover_sim", **{name: value})
        assert not r.successful and words in r.reason, (name, r.reason)

    resp = ros.result(pause.call_async(SetBool.Request(data=True)), 10)
    assert resp.success and "paused" in resp.message
    time.sleep(0.3)
    ros.spin_until(lambda: True, 0.2)
    n_paused = len(events)
    time.sleep(1.5)                                   # 3 s of simulated time would be 2+ steps
    ros.executor.spin_once(timeout_sec=0.2)
    ros.spin_until(lambda: True, 0.3)
    assert len(events) == n_paused, "events while paused"
    assert ros.result(pause.call_async(SetBool.Request(data=False)), 10).success
    ros.spin_until(lambda: len(events) > n_paused, 20, "events after resuming")

    # a perturbed start falls: a FALL event with the reason, then silence; reset walks again
    rs = _set_params(ros, "rollover_sim", perturb=0.05, real_time_factor=0.0)
    assert all(r.successful for r in rs), [r.reason for r in rs]
    ros.spin_until(lambda: any(e.event == GaitEvent.FALL for e in events), 30, "the FALL event")
    fall = [e for e in events if e.event == GaitEvent.FALL][-1]
    assert "flight" in fall.message or "fell" in fall.message or fall.message
    n_fallen = len(events)
    ros.spin_until(lambda: True, 0.5)
    assert len(events) == n_fallen and events[-1].event == GaitEvent.FALL
    (r,) = _set_params(ros, "rollover_sim", perturb=0.0)
    assert r.successful
    resp = ros.result(reset.call_async(Trigger.Request()), 20)
    assert resp.success, resp.message
    ros.spin_until(lambda: sum(e.event == GaitEvent.TOE_OFF for e in events[n_fallen:]) >= 2, 30,
                   "steps after the reset")
    stamps = [_t(e.header.stamp) for e in events]
    assert stamps == sorted(stamps), "ROS time went backwards across resets"
