"""Helpers of the reliability tests (tests/ros/test_reliability_*.py): a sweep grid whose answers
do not depend on timing, the in-process reference of it, result comparison, process probes
(/proc: RSS, mapped Fast DDS shared-memory files) and bounded waits.

The grid: one row of shapes (ra from 0.153 to 0.573 m in steps of 0.03, rb = 0.363 m). The core's
scheduler seeds it at the nominal foot (0.363, 0.363), whose cold answer is the nominal gait in
every process, and then runs two chains outwards. Every point has exactly one neighbour that can
be solved before it (the one towards the seed), so every request the sweep manager sends carries
the same warm start (that neighbour's fixed point, foot and slope) however the points are spread
over servers, retried, timed out or resumed: the answers are the same to the last bit in every
run, and the in-process computation below gives them too.
"""
from __future__ import annotations

import functools
import math
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

CHAIN_RA = [round(0.363 + 0.03 * i, 3) for i in range(-7, 8)]     # 0.153 ... 0.573, 15 shapes
CHAIN_RB = [0.363]

# GaitResult fields compared between runs (everything but the stamps)
EXACT_FIELDS = ("found", "stable", "status", "message", "iterations")
NUMBER_FIELDS = ("velocity", "step_length", "step_period", "cot", "peak_grf", "peak_grf_normalized",
                 "required_friction", "max_abs_eigenvalue", "residual")


def key(row: dict) -> tuple[float, float, float]:
    return (round(row["ra"], 12), round(row["rb"], 12), round(row["slope"], 12))


def by_key(rows: Iterable[dict]) -> dict[tuple, dict]:
    """{shape key: row}; fails if a shape occurs twice."""
    out: dict[tuple, dict] = {}
    for r in rows:
        k = key(r)
        assert k not in out, f"shape {k} recorded twice"
        out[k] = r
    return out


def assert_same_results(rows: list[dict], reference: list[dict], tol: float = 1e-9, what: str = "run") -> None:
    """Every shape of `reference` exactly once in `rows`, with the same numbers (to tol)."""
    got, want = by_key(rows), by_key(reference)
    assert set(got) == set(want), f"{what}: missing {sorted(set(want) - set(got))}, extra {sorted(set(got) - set(want))}"
    for k, w in want.items():
        g = got[k]
        for f in EXACT_FIELDS:
            assert g[f] == w[f], (what, k, f, g[f], w[f])
        for f in NUMBER_FIELDS:
            a, b = g[f], w[f]
            assert (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol, (what, k, f, a, b)
        np.testing.assert_allclose(g["fixed_point"], w["fixed_point"], rtol=0, atol=tol, err_msg=f"{what} {k}")
        np.testing.assert_allclose(np.asarray(g["eigenvalues"], dtype=complex),
                                   np.asarray(w["eigenvalues"], dtype=complex), rtol=0, atol=tol,
                                   err_msg=f"{what} {k}")
        for f in ("hip_mass", "foot_mass", "foot_mass_offset", "stiffness", "damping", "natural_leg_length",
                  "gravity"):
            assert g[f] == w[f], (what, k, f)


@functools.lru_cache(maxsize=4)
def _reference(ra: tuple, rb: tuple) -> tuple:
    from rollover import bags
    from rollover.gait import find_gait
    from rollover.params import NOMINAL
    from rollover.records import gait_from_row, gait_result
    from rollover.sweep import Scheduler, plan
    tasks = plan(list(ra), list(rb), [NOMINAL.slope], NOMINAL)
    sched = Scheduler(tasks, NOMINAL)
    rows = []
    while not sched.finished:
        item = sched.next()
        assert item is not None
        task, start = item
        # what the sweep manager sends and the gait server does (FindGait with guess_is_gait: the
        # neighbour's fixed point, foot and slope; no Jacobian, since bag rows do not carry one)
        if start is None:
            g = find_gait(task.params, time_budget_s=30.0)
        else:
            g = find_gait(task.params, guess=np.asarray(start[1], dtype=float), guess_params=start[0],
                          time_budget_s=30.0)
        row = bags.flatten_gait(gait_result(g))
        rows.append(row)
        sched.complete(task.key, gait_from_row(row, NOMINAL))
    return tuple(rows)


def chain_reference(ra=CHAIN_RA, rb=CHAIN_RB) -> list[dict]:
    """The grid's results computed in this process the way the ROS nodes compute them."""
    return [dict(r) for r in _reference(tuple(ra), tuple(rb))]


# --- processes -------------------------------------------------------------------------------

def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmRSS for pid {pid}")


SHM_PREFIXES = ("fastrtps_", "fastdds_", "sem.fastrtps_", "sem.fastdds_")


def shm_files() -> set[str]:
    """Fast DDS files in /dev/shm (segments, port files, their mutexes)."""
    try:
        return {n for n in os.listdir("/dev/shm") if n.startswith(SHM_PREFIXES)}
    except FileNotFoundError:
        return set()


def mapped_shm(pid: int) -> set[str]:
    """The Fast DDS /dev/shm files process pid has mapped (its own segments and ports among them)."""
    out = set()
    try:
        text = Path(f"/proc/{pid}/maps").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return out
    for line in text.splitlines():
        i = line.find("/dev/shm/")
        if i >= 0:
            name = line[i + len("/dev/shm/"):].split(" ")[0]
            if name.startswith(SHM_PREFIXES):
                out.add(name)
    return out


def mapped_by_live_processes() -> set[str]:
    out: set[str] = set()
    for d in os.listdir("/proc"):
        if d.isdigit():
            out |= mapped_shm(int(d))
    return out


def _locked(path: Path) -> bool:
    """Whether someone holds the flock of a Fast DDS lock file (`fastdds shm clean`'s test)."""
    import fcntl
    try:
        with open(path, "rb") as f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(f, fcntl.LOCK_UN)
            return False
    except FileNotFoundError:
        return False


def _base(name: str) -> str:
    """The segment or port a Fast DDS file belongs to (fastrtps_X for fastrtps_X_el, sem.fastrtps_X_mutex)."""
    if name.startswith("sem.") and name.endswith("_mutex"):
        return name[4:-6]
    if name.endswith(("_el", "_sl")):
        return name[:-3]
    return name


def leaked(own: set[str], existed_before: set[str]) -> set[str]:
    """Of the files a (now dead) process had mapped and that appeared after `existed_before` was
    taken, those still in /dev/shm whose segment or port has no live owner: its lock file
    (<name>_el or _sl, held by the owner while it lives) is not held, and, for a port whose lock
    file is gone, no live process maps it either (a port whose owner exited while another live
    process still has it open stays until that one closes it)."""
    candidates = (own - existed_before) & shm_files()
    if not candidates:
        return set()
    mapped = mapped_by_live_processes()
    out = set()
    for name in candidates:
        base = _base(name)
        locks = [Path("/dev/shm") / f"{base}{s}" for s in ("_el", "_sl")]
        if any(_locked(p) for p in locks):
            continue
        if not any(p.exists() for p in locks) and base in mapped:
            continue
        out.add(name)
    return out


def wait_for(cond: Callable[[], Any], timeout: float, what: str, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def wait_exit(p: subprocess.Popen, timeout: float) -> int:
    """The exit code of p within timeout s, else SIGKILL it and fail."""
    try:
        return p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        raise AssertionError(f"pid {p.pid} did not exit within {timeout} s") from None


def signal_alive(pid: int, sig: int) -> bool:
    try:
        os.kill(pid, sig)
        return True
    except ProcessLookupError:
        return False


def cont_and_kill(pids: Iterable[int]) -> None:
    """For teardown: wake stopped processes and kill them."""
    for pid in pids:
        signal_alive(pid, signal.SIGCONT)
        signal_alive(pid, signal.SIGKILL)
