"""rollover-launch: nodes from one YAML as separate processes, Ctrl-C forwarded, exit codes."""
from __future__ import annotations

import re
import signal
import subprocess
import time

import pytest
import yaml

from rosutil import PY, ros_env

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")


def _yaml(tmp_path, **sections):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({k: {"ros__parameters": v} for k, v in sections.items()}))
    return path


def _pids(log_path, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = re.search(r"started (.*)", log_path.read_text())
        if m:
            return {label: int(pid) for label, pid in re.findall(r"(\w+) \(pid (\d+)\)", m.group(1))}
        time.sleep(0.1)
    raise AssertionError("the launcher did not start its nodes")


def _stop(p, sig=signal.SIGINT, timeout=30):
    p.send_signal(sig)
    try:
        return p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        raise


def test_launch_params_and_clean_ctrl_c(domain_id, ros, tmp_path):
    from rollover_interfaces.msg import FootShape
    from rollover_interfaces.srv import FindGait
    params = _yaml(tmp_path, rollover_launch={"gait_servers": 2, "sim": False, "sweep": True},
                   rollover_gait_server={"max_iterations_cap": 7})
    log = tmp_path / "launch.log"
    with open(log, "wb") as f:
        p = subprocess.Popen([PY, "-m", "rollover_ros.launcher", str(params)], env=ros_env(domain_id),
                             stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        pids = _pids(log)
        assert set(pids) == {"gait_0", "gait_1", "rollover_sweep"}
        cli = ros.node.create_client(FindGait, "/rollover/gait_1/find_gait")
        ros.spin_until(cli.service_is_ready, 30, "/rollover/gait_1/find_gait")
        req = FindGait.Request(foot=FootShape(ra=0.363, rb=0.363), max_iterations=100)
        res = ros.result(cli.call_async(req), 30).result
        assert res.found and "clamped from 100 to 7" in res.message      # the YAML reached the node
        rc = _stop(p)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    text = log.read_text()
    assert rc == 0, text
    assert "Traceback" not in text and "died" not in text, text
    for pid in pids.values():                       # every child is gone
        with pytest.raises(ProcessLookupError):
            import os
            os.kill(pid, 0)


def test_a_node_that_dies_makes_the_exit_code_nonzero(domain_id, tmp_path):
    params = _yaml(tmp_path, rollover_launch={"gait_servers": 1, "sim": False, "sweep": False})
    log = tmp_path / "launch.log"
    with open(log, "wb") as f:
        p = subprocess.Popen([PY, "-m", "rollover_ros.launcher", str(params)], env=ros_env(domain_id),
                             stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        pids = _pids(log)
        time.sleep(1.0)
        import os
        os.kill(pids["gait_0"], signal.SIGKILL)
        deadline = time.monotonic() + 20
        while p.poll() is None and time.monotonic() < deadline:   # its only child died: it ends
            time.sleep(0.1)
        rc = p.wait(timeout=5) if p.poll() is None else p.returncode
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert rc == 1 and "gait_0 died (signal 9)" in log.read_text()


def test_bad_yaml_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("rollover_sim: [1, 2\n")
    r = subprocess.run([PY, "-m", "rollover_ros.launcher", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not valid YAML" in r.stderr
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("something_else:\n  ros__parameters: {}\n")
    r = subprocess.run([PY, "-m", "rollover_ros.launcher", str(unknown)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "unknown section" in r.stderr
