"""Send one RunSweep goal from a process of its own and wait for the result (bounded waits).

    python tests/ros/goal_client.py --bag PATH --ra 0.2,0.3 --rb 0.363 [--servers N] [--timeout S]

Waits (up to --timeout) for /rollover/run_sweep and, with --servers N, until N services named
/rollover/gait_*/find_gait are in its graph; then sends the goal and waits for the result.
Prints one JSON line {"status": ..., "total": ..., "found": ..., "skipped": ..., "feedback": n}
and exits 0 if the goal succeeded. Used where the test process cannot take part itself (the
multi-host test: this runs in a network namespace of its own).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bag", required=True)
    ap.add_argument("--ra", required=True)
    ap.add_argument("--rb", required=True)
    ap.add_argument("--servers", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=120.0)
    a = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient
    from rollover_interfaces.action import RunSweep

    deadline = time.monotonic() + a.timeout
    rclpy.init()
    node = rclpy.create_node(f"goal_client_{os.getpid()}")
    client = ActionClient(node, RunSweep, "/rollover/run_sweep")
    feedback = []
    try:
        def until(cond, what):
            while not cond():
                if time.monotonic() > deadline:
                    print(f"goal_client: timed out waiting for {what}", file=sys.stderr)
                    raise SystemExit(1)
                rclpy.spin_once(node, timeout_sec=0.05)

        until(client.server_is_ready, "/rollover/run_sweep")
        pattern = re.compile(r"^/rollover/gait_[^/]+/find_gait$")
        until(lambda: sum(bool(pattern.match(n)) for n, _ in node.get_service_names_and_types()) >= a.servers,
              f"{a.servers} gait servers")
        goal = RunSweep.Goal(ra_values=[float(v) for v in a.ra.split(",")],
                             rb_values=[float(v) for v in a.rb.split(",")], bag_path=a.bag)
        for attempt in range(3):          # a goal sent before the server matched this client is lost
            fut = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback.done))
            t = time.monotonic() + 10
            while not fut.done() and time.monotonic() < min(t, deadline):
                rclpy.spin_once(node, timeout_sec=0.05)
            if fut.done():
                break
        until(fut.done, "the goal response")
        handle = fut.result()
        if not handle.accepted:
            print("goal_client: goal rejected", file=sys.stderr)
            return 1
        res_fut = handle.get_result_async()
        until(res_fut.done, "the result")
        wrapped = res_fut.result()
        r = wrapped.result
        print(json.dumps({"status": int(wrapped.status), "total": r.total, "found": r.found, "skipped": r.skipped,
                          "bag_path": r.bag_path, "feedback": len(feedback)}), flush=True)
        return 0 if wrapped.status == GoalStatus.STATUS_SUCCEEDED else 1
    finally:
        client.destroy()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
