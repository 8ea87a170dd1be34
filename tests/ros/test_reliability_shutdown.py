"""Issue 6, item 5: clean shutdown.

SIGINT and SIGTERM stop every node (simulator, gait server, sweep manager) with exit code 0 and
no traceback, idle or busy (the simulator publishing, a gait server inside a long search, a
sweep manager mid-sweep: its bag closed and complete); the launcher with its children likewise;
the launcher's exit code is non-zero when a child died (SIGKILLed under it). No Fast DDS
shared-memory file is left behind: each process's own files (those in /dev/shm it had mapped,
created after the test started) are gone once it has exited; after a SIGKILL, once the launcher
(which runs `fastdds shm clean`) has exited.
"""
from __future__ import annotations

import re
import signal
import subprocess
import time

import pytest
import yaml

from relutil import CHAIN_RA, CHAIN_RB, leaked, mapped_shm, shm_files, wait_exit, wait_for
from rosutil import PY, ros_env
from test_sweep_manager import Sweep, rosbags_gaits

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

STOP_BOUND_S = 30.0
SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}


def assert_clean(label: str, rc: int, log: str) -> None:
    assert rc == 0, f"{label}: exit code {rc}\n{log[-3000:]}"
    assert "Traceback" not in log, f"{label}:\n{log[-3000:]}"


def node_ready(ros, name: str, namespace: str = "/") -> bool:
    return (name, namespace) in ros.node.get_node_names_and_namespaces()


def test_nodes_stop_cleanly_on_sigint_and_sigterm(procs, ros, tmp_path):
    from rollover import bags
    from rollover_interfaces.msg import FootShape
    from rollover_interfaces.srv import FindGait

    before = shm_files()
    started = {}
    for sig in SIGNALS:
        s = sig.lower()
        started[f"sim_{s}"] = (procs.module(f"sim_{s}", "rollover_ros.sim_node", "--name", f"sim_{s}"), f"sim_{s}", "/")
        started[f"sweep_{s}"] = (procs.module(f"sweep_{s}", "rollover_ros.sweep_manager", "--name", f"sweep_{s}"),
                                 f"sweep_{s}", "/rollover")
    for i, sig in enumerate(SIGNALS):          # idle gait servers and busy ones
        for busy in (False, True):
            idx = 30 + 2 * i + busy
            label = f"gait_{sig.lower()}{'_busy' if busy else ''}"
            started[label] = (procs.module(label, "rollover_ros.gait_server", "--index", str(idx)), f"gait_{idx}",
                              "/rollover")
    ros.spin_until(lambda: all(node_ready(ros, n, ns) for _, n, ns in started.values()), 60, "every node")
    # the busy gait servers get a long search (a walker far from Table I: continuation until the
    # server's time limit, 30 s, ends it)
    far = FindGait.Request(foot=FootShape(ra=0.363, rb=0.363))
    far.params.natural_leg_length = 50.0
    pending = []
    for label, (p, name, _) in started.items():
        if label.endswith("_busy"):
            c = ros.node.create_client(FindGait, f"/rollover/{name}/find_gait")
            ros.spin_until(c.service_is_ready, 30, name)
            pending.append(c.call_async(far))
    time.sleep(1.0)                           # the searches are running; the simulators walking
    own = {label: mapped_shm(p.pid) for label, (p, _, _) in started.items()}
    assert all(own.values()), own             # each process maps its own segments
    ros.executor.spin_once(timeout_sec=0.1)
    assert not any(f.done() for f in pending), "a long search ended before the signal"
    for label, (p, _, _) in started.items():
        p.send_signal(SIGNALS["SIGINT" if "sigint" in label else "SIGTERM"])
    rcs = {label: wait_exit(p, STOP_BOUND_S) for label, (p, _, _) in started.items()}
    for label in started:
        assert_clean(label, rcs[label], procs.log(label))
    left = {label: leaked(own[label], before) for label in started}
    assert not any(left.values()), f"shared memory left behind: {left}"

    # a sweep manager stopped mid-sweep: the goal is aborted, its bag closed (rosbags reads it as is)
    for sig, signum in SIGNALS.items():
        for i in range(2):
            procs.module(f"gait_{i}_{sig}", "rollover_ros.gait_server", "--index", str(40 + i))
        manager = procs.module(f"sweep_mid_{sig}", "rollover_ros.sweep_manager", "--name", f"sweep_mid_{sig}")
        ros.spin_until(lambda: node_ready(ros, f"sweep_mid_{sig}", "/rollover"), 60, "the manager")
        bag = tmp_path / f"mid_{sig}"
        sweep = Sweep(ros, CHAIN_RA, CHAIN_RB, bag)
        sweep.wait_feedback(3)
        own = mapped_shm(manager.pid)
        manager.send_signal(signum)
        rc = wait_exit(manager, STOP_BOUND_S)
        assert_clean(f"sweep manager ({sig} mid-sweep)", rc, procs.log(f"sweep_mid_{sig}"))
        assert "the bag" in procs.log(f"sweep_mid_{sig}") and "is closed" in procs.log(f"sweep_mid_{sig}")
        assert not leaked(own, before)
        msgs = rosbags_gaits(bag)                                 # complete: no repair needed
        assert 3 <= len(msgs) == len(bags.read_gaits(bag)) < len(CHAIN_RA)
        info = bags.bag_info(bag)
        assert info["complete"] and info["metadata_consistent"], info       # footer written, metadata right
        sweep.client.destroy()
        for i in range(2):
            for label, p, _ in procs.procs:
                if label == f"gait_{i}_{sig}":
                    p.send_signal(signum)
                    assert_clean(label, wait_exit(p, STOP_BOUND_S), procs.log(label))


def _yaml(tmp_path, **sections):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({k: {"ros__parameters": v} for k, v in sections.items()}))
    return path


def _pids(log_path, timeout=30):
    def started():
        m = re.search(r"started (.*)", log_path.read_text())
        return m and {label: int(pid) for label, pid in re.findall(r"(\w+) \(pid (\d+)\)", m.group(1))}
    return wait_for(started, timeout, "the launcher's children")


def _launch(domain_id, tmp_path, name, **sections):
    log = tmp_path / f"{name}.log"
    with open(log, "wb") as f:
        p = subprocess.Popen([PY, "-m", "rollover_ros.launcher", str(_yaml(tmp_path, **sections))],
                             env=ros_env(domain_id), stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
    return p, log


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGKILL a child"])
def test_launcher_stops_its_children_and_reports_deaths(domain_id, ros, tmp_path, sig):
    before = shm_files()
    killed_child = sig.startswith("SIGKILL")
    p, log = _launch(domain_id, tmp_path, "launch", rollover_launch={"gait_servers": 2, "sim": not killed_child,
                                                                      "sweep": True})
    try:
        pids = _pids(log)
        assert set(pids) == {"gait_0", "gait_1", "rollover_sweep"} | ({"rollover_sim"} if not killed_child else set())
        expected = [("gait_0", "/rollover"), ("gait_1", "/rollover"), ("rollover_sweep", "/rollover")]
        if not killed_child:
            expected.append(("rollover_sim", "/"))
        ros.spin_until(lambda: all(node_ready(ros, n, ns) for n, ns in expected), 60, "the launched nodes")
        own = {label: mapped_shm(pid) for label, pid in pids.items()}
        assert all(own.values()), own
        if killed_child:
            import os
            os.kill(pids["gait_1"], signal.SIGKILL)
            wait_for(lambda: "gait_1 died (signal 9)" in log.read_text(), 20, "the launcher to notice")
            assert p.poll() is None, "the launcher stopped when one child of three died"
            p.send_signal(signal.SIGINT)
        else:
            p.send_signal(SIGNALS[sig])
        rc = wait_exit(p, 60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    text = log.read_text()
    for label, pid in pids.items():
        assert not _alive(pid), f"{label} survived the launcher"
    if killed_child:
        assert rc == 1, text
        assert "Traceback" not in text, text
        assert text.count("died") == 1, text        # only the killed one: the others stopped cleanly
    else:
        assert_clean(f"rollover-launch ({sig})", rc, text)
        assert "died" not in text, text
    left = {label: leaked(files, before) for label, files in own.items()}
    assert not any(left.values()), f"shared memory left behind: {left}"
