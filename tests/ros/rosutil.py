"""Helpers of the ROS node tests (processes, environment, bounded waits); fixtures in conftest."""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
PY = sys.executable
FASTDDS = pathlib.Path(sys.executable).with_name("fastdds")


def ros_env(domain: int, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_PYTHON_CHECK_FIELDS="1", PYTHONUNBUFFERED="1", PYTHONDONTWRITEBYTECODE="1")
    env.update(extra)
    return env


def _shm_names() -> set[str]:
    try:
        return set(os.listdir("/dev/shm"))
    except OSError:
        return set()


def shm_clean() -> None:
    subprocess.run([str(FASTDDS), "shm", "clean"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   timeout=30, check=False)


class Procs:
    """Node processes of one test: started with the test's domain, logs in tmp_path, stopped
    (SIGINT, then SIGKILL after a grace period) at teardown."""

    def __init__(self, domain: int, log_dir: pathlib.Path) -> None:
        self.domain = domain
        self.log_dir = log_dir
        self.procs: list[tuple[str, subprocess.Popen, pathlib.Path]] = []
        self.killed = False
        self.shm_before = _shm_names()

    def start(self, label: str, args: list[str], **env: str) -> subprocess.Popen:
        log = self.log_dir / f"{label}.log"
        f = open(log, "wb")
        p = subprocess.Popen(args, env=ros_env(self.domain, **env), stdout=f, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, cwd=str(ROOT), start_new_session=True)
        f.close()
        self.procs.append((label, p, log))
        return p

    def module(self, label: str, module: str, *args: str, **env: str) -> subprocess.Popen:
        return self.start(label, [PY, "-m", module, *args], **env)

    def kill(self, p: subprocess.Popen) -> None:
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        self.killed = True

    def log(self, label: str) -> str:
        for name, _, path in self.procs:
            if name == label:
                return path.read_text(errors="replace")
        return ""

    def stop_all(self, grace: float = 10.0) -> dict[str, int]:
        rcs: dict[str, int] = {}
        for _, p, _ in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        for label, p, _ in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                self.killed = True
            rcs[label] = p.returncode
            if p.returncode == -signal.SIGKILL:
                self.killed = True
        if self.killed:
            shm_clean()
            # port files of the survivors that a killed process had open (shm clean misses them)
            from rollover_ros.launcher import remove_orphan_ports
            remove_orphan_ports(_shm_names() - self.shm_before)
        return rcs

    def dump(self) -> str:
        return "\n".join(f"--- {label} (rc {p.poll()}) ---\n{path.read_text(errors='replace')[-4000:]}"
                         for label, p, path in self.procs)


class Ros:
    def __init__(self, node, executor) -> None:
        self.node = node
        self.executor = executor

    def spin_until(self, cond, timeout: float, what: str = "condition"):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            v = cond()
            if v:
                return v
            self.executor.spin_once(timeout_sec=0.05)
        v = cond()
        assert v, f"timed out after {timeout} s waiting for {what}"
        return v

    def result(self, future, timeout: float, what: str = "a response"):
        self.spin_until(future.done, timeout, what)
        return future.result()
