"""rollover_sweep with two gait servers, all in their own processes, driven through the RunSweep
action from this one: the bag holds every point once with the core's numbers; cancel leaves a
readable bag; a SIGKILLed manager loses nothing it reported, and the goal run again completes."""
from __future__ import annotations

import collections
import re
import time
from pathlib import Path

import numpy as np
import pytest

from rollover import bags
from rollover.gait import find_gait
from rollover.params import NOMINAL

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

RA = [0.2, 0.28, 0.363]
RB = [0.2, 0.28, 0.363]


def start_nodes(procs, servers=2, manager=True):
    for i in range(servers):
        procs.module(f"gait_{i}", "rollover_ros.gait_server", "--index", str(i))
    if manager:
        return start_manager(procs)


def start_manager(procs, label="sweep", name="rollover_sweep"):
    return procs.module(label, "rollover_ros.sweep_manager", "--name", name)


def wait_for_action_node(ros, name, timeout=40):
    """Until node /rollover/<name> offers the RunSweep goal service in this process's graph view
    (after a SIGKILL the dead manager's endpoints linger there until its lease runs out)."""
    def offered():
        try:
            names = ros.node.get_service_names_and_types_by_node(name, "/rollover")
        except Exception:  # noqa: BLE001 - the node is not known yet
            return False
        return any(n == "/rollover/run_sweep/_action/send_goal" for n, _ in names)
    ros.spin_until(offered, timeout, f"/rollover/{name}'s RunSweep action")


class Sweep:
    """One RunSweep goal sent from the test's node, its feedback and result."""

    def __init__(self, ros, ra, rb, bag, slopes=()):
        from rclpy.action import ActionClient
        from rollover_interfaces.action import RunSweep
        self.ros = ros
        self.client = ActionClient(ros.node, RunSweep, "/rollover/run_sweep")
        ros.spin_until(self.client.server_is_ready, 40, "/rollover/run_sweep")
        self.feedback = []
        goal = RunSweep.Goal(ra_values=list(ra), rb_values=list(rb), slopes=list(slopes), bag_path=str(bag))
        for attempt in range(3):     # a goal sent before the server matched this client is lost: resend
            fut = self.client.send_goal_async(goal, feedback_callback=self._fb)
            try:
                ros.spin_until(fut.done, 10, "the goal response")
                break
            except AssertionError:
                if attempt == 2:
                    raise
        self.handle = fut.result()
        assert self.handle.accepted
        self.result_future = self.handle.get_result_async()

    def _fb(self, msg):
        self.feedback.append(msg.feedback)

    def wait(self, timeout=120):
        return self.ros.result(self.result_future, timeout, "the sweep result")

    def wait_feedback(self, n, timeout=60):
        self.ros.spin_until(lambda: len(self.feedback) >= n or self.result_future.done(), timeout, f"{n} feedback")


def check_against_core(rows):
    """Each recorded point against a fresh core solve: found/status equal, numbers to the
    tolerance (the service warm-starts by Newton from a neighbour's fixed point, the core here by
    continuation from the nominal gait: the same fixed point to ~1e-9, Jacobians to ~1e-5)."""
    for r in rows:
        p = NOMINAL.replace(ra=r["ra"], rb=r["rb"], slope=r["slope"])
        g = find_gait(p)
        assert r["found"] == g.found and r["status"] == int(g.status), (r["ra"], r["rb"], r["message"])
        if not g.found:
            continue
        np.testing.assert_allclose(r["fixed_point"], g.fixed_point, rtol=0, atol=1e-7)
        for name in ("velocity", "step_length", "step_period", "cot", "peak_grf", "required_friction"):
            np.testing.assert_allclose(r[name], getattr(g, name), rtol=1e-6, err_msg=name)
        np.testing.assert_allclose(r["max_abs_eigenvalue"], g.max_abs_eigenvalue, atol=1e-4)
        if abs(g.max_abs_eigenvalue - 1.0) > 1e-3:
            assert r["stable"] == g.stable
        assert r["residual"] < 1e-9


def rosbags_gaits(bag: Path) -> list:
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == bags.GAIT_TOPIC]
        for c, _, raw in reader.messages(connections=conns):
            out.append(reader.deserialize(raw, c.msgtype))
    return out


def test_sweep_3x3_over_two_servers(procs, ros, tmp_path):
    from rollover_interfaces.srv import FindGait
    start_nodes(procs, servers=2)
    clients = [ros.node.create_client(FindGait, f"/rollover/gait_{i}/find_gait") for i in range(2)]
    ros.spin_until(lambda: all(c.service_is_ready() for c in clients), 40, "both gait servers")
    bag = tmp_path / "sweep3x3"
    sweep = Sweep(ros, RA, RB, bag)
    wrapped = sweep.wait()
    from action_msgs.msg import GoalStatus
    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
    res = wrapped.result
    assert res.total == 9 and res.skipped == 0 and res.bag_path == str(bag)
    assert sum(res.count_by_status) == 9 and res.found + res.failed == 9
    # feedback: in order, ending at 9 (feedback after the result may be dropped by the client)
    dones = [f.done for f in sweep.feedback]
    assert dones and dones == sorted(dones) and all(f.total == 9 for f in sweep.feedback)

    msgs = rosbags_gaits(bag)                       # rosbags reads the bag (metadata + complete MCAP)
    assert len(msgs) == 9
    keys = {(m.foot.ra, m.foot.rb) for m in msgs}
    assert keys == {(a, b) for a in RA for b in RB}
    for m in msgs:
        assert m.params.slope == pytest.approx(NOMINAL.slope) and m.params.hip_mass == NOMINAL.M
        assert len(m.fixed_point) == 8 and len(m.eigenvalues_real) == len(m.eigenvalues_imag)
    rows = bags.read_gaits(bag)
    assert len(rows) == 9
    assert res.found == sum(r["found"] for r in rows) and res.stable == sum(r["stable"] for r in rows)
    check_against_core(rows)
    counts = collections.Counter(r["status"] for r in rows)
    assert [res.count_by_status[s] for s in counts] == list(counts.values())
    # both servers answered (the manager logs its results per server at the end of a goal)
    log = ""
    for _ in range(50):
        log = procs.log("sweep")
        if "results per server" in log:
            break
        time.sleep(0.1)
    per = dict(re.findall(r"(/rollover/gait_\d)/find_gait: (\d+)", log.split("results per server:")[-1]))
    assert set(per) == {"/rollover/gait_0", "/rollover/gait_1"} and all(int(v) > 0 for v in per.values()), log
    assert sum(int(v) for v in per.values()) == 9

    # a fine grid (neighbours within a continuation step): warm starts from a neighbour's fixed
    # point (warm_start auto), the same gaits as the core
    fine = tmp_path / "fine"
    res = Sweep(ros, [0.35, 0.36], [0.34, 0.35, 0.36], fine).wait().result
    assert res.total == 6 and res.found == 6
    check_against_core(bags.read_gaits(fine))


def test_cancel_leaves_a_readable_bag(procs, ros, tmp_path):
    start_nodes(procs, servers=2)
    bag = tmp_path / "cancelled"
    ra = list(np.linspace(0.15, 0.363, 5))
    rb = list(np.linspace(0.15, 0.363, 5))
    sweep = Sweep(ros, ra, rb, bag)
    sweep.wait_feedback(2)
    assert ros.result(sweep.handle.cancel_goal_async(), 20, "the cancel response") is not None
    wrapped = sweep.wait()
    from action_msgs.msg import GoalStatus
    assert wrapped.status == GoalStatus.STATUS_CANCELED, wrapped.status
    res = wrapped.result
    msgs = rosbags_gaits(bag)
    rows = bags.read_gaits(bag)
    assert 2 <= len(rows) < 25 and len(msgs) == len(rows)
    assert len({(r["ra"], r["rb"]) for r in rows}) == len(rows)
    assert res.total == 25 and sum(res.count_by_status) == len(rows)


def test_killed_manager_resumes_with_each_point_once(procs, ros, tmp_path):
    start_nodes(procs, servers=2, manager=False)
    manager = start_manager(procs, "sweep_1")
    bag = tmp_path / "killed"
    ra = [0.2, 0.25, 0.3, 0.363]
    rb = [0.2, 0.28, 0.363]
    sweep = Sweep(ros, ra, rb, bag)
    sweep.wait_feedback(3)
    assert not sweep.result_future.done(), "the sweep ended before it could be killed"
    procs.kill(manager)                              # SIGKILL: no chance to close the bag
    reported = max(f.done for f in sweep.feedback)
    rows = bags.read_gaits(bag)                     # readable as it is, up to the last result
    assert len(rows) >= reported
    assert len({(r["ra"], r["rb"]) for r in rows}) == len(rows)
    sweep.client.destroy()

    from rosutil import shm_clean
    shm_clean()                                     # the killed process's shared memory
    start_manager(procs, "sweep_2", "rollover_sweep_2")
    wait_for_action_node(ros, "rollover_sweep_2")
    again = Sweep(ros, ra, rb, bag)
    res = again.wait().result
    assert res.total == 12 and res.skipped == len(rows) and sum(res.count_by_status) == 12
    rows = bags.read_gaits(bag)
    assert sorted((r["ra"], r["rb"]) for r in rows) == sorted((a, b) for a in ra for b in rb)
    assert len(rosbags_gaits(bag)) == 12            # every file complete again (repaired on resume)
    assert bags.bag_info(bag)["message_count"] >= 12
