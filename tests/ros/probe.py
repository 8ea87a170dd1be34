"""A subscriber in its own process: records the raw CDR bytes of some topics to a pickle.

    python tests/ros/probe.py --out rec.pkl --topic /walker/joint_states=sensor_msgs/msg/JointState ...
        [--idle 2.0] [--max-time 60] [--until-count TOPIC=N]

Subscriptions are RELIABLE / KEEP_ALL, taken with `take_message` in a tight loop (rclpy's executor
costs ~100 us a callback; this costs ~5 us a message), so it keeps up with the simulator at 10x
real time and more. It stops after --idle seconds without a message (once one arrived), when a
--until-count is reached, or after --max-time. Output: {topic: [(recv_monotonic_ns, bytes), ...],
'_meta': {...}}. Used by the tests and by bench/ros_sim_throughput.py.
"""
from __future__ import annotations

import argparse
import importlib
import os
import pickle
import sys
import time


def msg_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--topic", action="append", default=[], help="NAME=pkg/msg/Type")
    ap.add_argument("--idle", type=float, default=2.0)
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--until-count", default=None, help="TOPIC=N: stop when TOPIC has N messages")
    ap.add_argument("--ready-file", default=None)
    a = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node(f"probe_{os.getpid()}")
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    subs = []
    rec: dict = {}
    for spec in a.topic:
        name, type_name = spec.split("=")
        cls = msg_class(type_name)
        s = node.create_subscription(cls, name, lambda m: None, qos, raw=True)
        subs.append((name, cls, s.handle.take_message, s))
        rec[name] = []
    until = None
    if a.until_count:
        t, n = a.until_count.rsplit("=", 1)
        until = (t, int(n))
    if a.ready_file:
        with open(a.ready_file, "w") as f:
            f.write("ready\n")
    t_start = time.monotonic()
    first = None
    last = time.monotonic()
    try:
        while True:
            got = False
            for name, cls, take, _ in subs:
                lst = rec[name]
                while True:
                    r = take(cls, True)
                    if r is None:
                        break
                    lst.append((time.monotonic_ns(), r[0]))
                    got = True
            now = time.monotonic()
            if got:
                last = now
                if first is None:
                    first = now
                if until and len(rec[until[0]]) >= until[1]:
                    break
            else:
                if first is not None and now - last > a.idle:
                    break
                time.sleep(0.0005)
            if now - t_start > a.max_time:
                break
    except KeyboardInterrupt:
        pass
    rec["_meta"] = {"first": first, "last": last, "counts": {k: len(v) for k, v in rec.items()}}
    with open(a.out + ".tmp", "wb") as f:
        pickle.dump(rec, f)
    os.replace(a.out + ".tmp", a.out)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
