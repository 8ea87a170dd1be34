"""`rollover sweep --ros`: send the grid to the sweep manager's RunSweep action and follow it.

If no sweep manager answers on /rollover/run_sweep, the nodes are started for the duration of
the sweep with the project's launcher (N gait servers and a sweep manager), and stopped after.
Every rclpy process here runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless told otherwise.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.node import Node  # noqa: E402

from rollover.params import Params  # noqa: E402
from rollover_interfaces.action import RunSweep  # noqa: E402

from .convert import params_to_msg  # noqa: E402

ACTION = "/rollover/run_sweep"


def _start_nodes(gait_servers: int) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("rollover-launch")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rollover_ros.launcher"]
    cmd += ["--gait-servers", str(gait_servers), "--no-sim"]
    return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)


def run_ros_sweep(ra: Sequence[float], rb: Sequence[float], slopes: Sequence[float], base: Params, out: str,
                  gait_servers: int = 2, progress: Callable[[int, int], None] | None = None,
                  wait_s: float = 3.0) -> int:
    rclpy.init()
    node = Node("rollover_sweep_client")
    client = ActionClient(node, RunSweep, ACTION)
    launched = None
    try:
        if not client.wait_for_server(timeout_sec=wait_s):
            print(f"no sweep manager on {ACTION}: starting {gait_servers} gait servers and a sweep manager",
                  file=sys.stderr)
            launched = _start_nodes(gait_servers)
            if not client.wait_for_server(timeout_sec=60.0):
                print("rollover: error: the sweep manager did not come up within 60 s", file=sys.stderr)
                return 1
        goal = RunSweep.Goal()
        goal.ra_values = [float(v) for v in ra]
        goal.rb_values = [float(v) for v in rb]
        goal.slopes = [float(v) for v in slopes]
        goal.params = params_to_msg(base)
        goal.bag_path = str(Path(out).resolve())
        total = len(ra) * len(rb) * len(slopes)

        def on_feedback(fb) -> None:
            if progress:
                progress(int(fb.feedback.done), int(fb.feedback.total))

        t0 = time.perf_counter()
        fut = client.send_goal_async(goal, feedback_callback=on_feedback)
        rclpy.spin_until_future_complete(node, fut)
        handle = fut.result()
        if handle is None or not handle.accepted:
            print("rollover: error: the sweep manager rejected the goal", file=sys.stderr)
            return 1
        res_fut = handle.get_result_async()
        try:
            rclpy.spin_until_future_complete(node, res_fut)
        except KeyboardInterrupt:
            handle.cancel_goal_async()
            print("rollover: cancelled; the bag holds what was done", file=sys.stderr)
            return 130
        r = res_fut.result().result
        if progress:
            progress(total, total)
        print(f"{r.total} shapes x slopes: {r.found} gaits found, {r.stable} stable, {r.failed} without a gait, "
              f"{r.skipped} already in the bag; {time.perf_counter() - t0:.1f} s -> {r.bag_path}")
        return 0
    finally:
        client.destroy()
        node.destroy_node()
        rclpy.try_shutdown()
        if launched is not None:
            os.killpg(launched.pid, signal.SIGINT)
            try:
                launched.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(launched.pid, signal.SIGKILL)
                launched.wait()
