"""Fixtures of the ROS node tests: a ROS_DOMAIN_ID of each test's own, node processes that are
always stopped, an in-process rclpy context on the same domain, bounded waits.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (loopback only). Domain ids
20..60 are handed out under a file lock in the temp directory, so concurrent pytest sessions on
one machine never share a domain.
"""
from __future__ import annotations

import fcntl
import gc
import os
import pathlib
import sys
import tempfile

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from rosutil import Procs, Ros  # noqa: E402

DOMAINS = range(20, 61)


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID no other test (of this or another session on this machine) is using."""
    lock_dir = pathlib.Path(tempfile.gettempdir()) / "rollover-ros-test-domains"
    lock_dir.mkdir(exist_ok=True)
    start = (os.getpid() * 7) % len(DOMAINS)
    for i in range(len(DOMAINS)):
        d = DOMAINS[(start + i) % len(DOMAINS)]
        f = open(lock_dir / f"{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.close()
            continue
        try:
            yield d
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            f.close()
        return
    pytest.fail("no free ROS_DOMAIN_ID in 20..60")


@pytest.fixture
def procs(domain_id, tmp_path, request):
    ps = Procs(domain_id, tmp_path)
    yield ps
    ps.stop_all()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        print(ps.dump())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@pytest.fixture
def ros(domain_id):
    """An rclpy context and node of the test process on the test's domain."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node(f"test_client_{os.getpid()}", context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    r = Ros(node, ex)
    try:
        yield r
    finally:
        for w in list(node.waitables):     # action clients
            try:
                w.destroy()
            except Exception:  # noqa: BLE001
                pass
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
        del r, node, ex
        # Free rclpy objects caught in reference cycles here, in this process: left for later,
        # a fork()ed child (the core's ProcessPoolExecutor sweeps in other tests) would collect
        # them and call into the DDS library it has no threads of, and crash.
        gc.collect()


