"""Simulator node throughput (issue 5): rollover_sim unpaced, every topic at 1 kHz of simulated
time, and a subscriber in another process (this one) that counts every message.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python bench/sim_throughput.py [--steps 10] [--json]

The node runs with real_time_factor 0, rate_hz = marker_rate_hz = clock_rate_hz = 1000,
steps N and wait_for_subscribers 1. Throughput = simulated seconds covered by joint_states
stamps / wall seconds between the first and the last joint_states message received. A topic
is complete when no stamp step exceeds 1.5 ms and the four data topics (joint_states, both
grf, energy) received the same count; "expected" is (t_last - t_first) * 1000 + 1 (samples
restart on a step-local grid at each toe-off, so it can be off by one per step).
The subscriber takes the raw CDR bytes straight from the subscriptions (no executor) and reads
only the stamp, so it costs as little as a Python subscriber can.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import random
import struct
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
PY = str(ROOT / ".venv" / "bin" / "python")
RATE = 1000.0
# topic -> (type import path, offset of the first stamp in the CDR payload or None)
TOPICS = {
    "walker/joint_states": ("sensor_msgs.msg", "JointState", 4),
    "walker/grf/left": ("geometry_msgs.msg", "WrenchStamped", 4),
    "walker/grf/right": ("geometry_msgs.msg", "WrenchStamped", 4),
    "walker/energy": ("rollover_interfaces.msg", "WalkerEnergy", 4),
    "/clock": ("rosgraph_msgs.msg", "Clock", 4),
    "walker/markers": ("visualization_msgs.msg", "MarkerArray", 8),    # markers[0].header.stamp
    "walker/events": ("rollover_interfaces.msg", "GaitEvent", None),   # a few per step
}
# every sample of these must arrive: no stamp step over 1.5 ms, the same count on each
DATA = ["walker/joint_states", "walker/grf/left", "walker/grf/right", "walker/energy"]


def measure(steps: int = 10, marker_rate: float = RATE, idle_s: float = 3.0, timeout_s: float = 300.0) -> dict:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(60, 99)))   # apart from concurrent tests
    import importlib

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node(f"bench_counter_{os.getpid()}")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    counts = {t: 0 for t in TOPICS}
    stamps: dict[str, list[float]] = {t: [] for t in TOPICS}
    first_wall = [None]
    last_wall = [None]

    def make_cb(topic: str, off: int | None):
        def cb(raw: bytes) -> None:
            now = time.perf_counter()
            counts[topic] += 1
            if off is not None:
                sec, nsec = struct.unpack_from("<iI", raw, off)
                stamps[topic].append(sec + 1e-9 * nsec)
            if topic == "walker/joint_states":
                if first_wall[0] is None:
                    first_wall[0] = now
                last_wall[0] = now
        return cb

    subs = []
    for topic, (mod, name, off) in TOPICS.items():
        typ = getattr(importlib.import_module(mod), name)
        subs.append(node.create_subscription(typ, topic, make_cb(topic, off), qos, raw=True))

    cmd = [PY, "-m", "rollover_ros.sim_node", "--ros-args",
           "-p", "real_time_factor:=0.0", "-p", f"rate_hz:={RATE}", "-p", f"marker_rate_hz:={float(marker_rate)}",
           "-p", f"clock_rate_hz:={RATE}", "-p", f"steps:={steps}", "-p", "wait_for_subscribers:=1"]
    import resource
    cpu0 = time.process_time()
    t_start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=str(ROOT), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = ""
    # A tight take loop instead of executor.spin: rclpy's executor costs ~100 us per message
    # (the subscriber, not the node, was then the bottleneck and lost messages); take_message
    # straight from each subscription's handle costs a few us.
    takers = [(s.handle, s.msg_type, s.callback) for s in subs]
    try:
        while True:
            got = False
            for handle, typ, cb in takers:
                with handle:
                    while True:
                        r = handle.take_message(typ, True)
                        if r is None:
                            break
                        cb(r[0])
                        got = True
            now = time.perf_counter()
            if got:
                continue
            if proc.poll() is not None:
                err = proc.stderr.read()
                break
            if last_wall[0] is not None and now - last_wall[0] > idle_s:
                break
            if now - t_start > timeout_s:
                err = "timeout"
                break
            time.sleep(0.0002)
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    sub_cpu = time.process_time() - cpu0
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    node_cpu = ru.ru_utime + ru.ru_stime

    js = stamps["walker/joint_states"]
    if len(js) < 2:
        return {"ok": False, "error": f"no data received (node rc={proc.returncode}): {err[-1500:]}"}
    sim_s = js[-1] - js[0]
    wall_s = last_wall[0] - first_wall[0]
    topics = {}
    complete = True
    for t in TOPICS:
        st = stamps[t]
        if st:
            rate = marker_rate if t == "walker/markers" else RATE
            expected = round((st[-1] - st[0]) * rate) + 1
            gaps = sum(1 for a, b in zip(st, st[1:]) if b - a > 1.5 / rate)
            if gaps:
                where = [(round(a, 4), round(b, 4)) for a, b in zip(st, st[1:]) if b - a > 1.5 / rate][:3]
        else:
            expected, gaps = None, None
        if t in DATA:
            complete &= counts[t] > 0 and gaps == 0 and counts[t] == counts[DATA[0]]
        topics[t] = {"received": counts[t], "expected": expected, "gaps": gaps}
        if gaps:
            topics[t]["gap_at"] = where
        close = [(round(a, 5), round(b, 5)) for a, b in zip(st, st[1:])
                 if b - a < 0.5 / (marker_rate if t == "walker/markers" else RATE)]
        if close:
            topics[t]["close_at"] = close[:3]
            topics[t]["close"] = len(close)
    return {"ok": True, "sim_s": sim_s, "wall_s": wall_s, "throughput": sim_s / wall_s if wall_s > 0 else float("nan"),
            "total_wall_s": last_wall[0] - t_start, "messages": sum(counts.values()), "complete": complete,
            "topics": topics, "steps": steps, "marker_rate_hz": marker_rate,
            "node_cpu_s": node_cpu, "subscriber_cpu_s": sub_cpu}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--marker-rate", type=float, default=RATE, help="marker_rate_hz (default 1000)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    r = measure(a.steps, a.marker_rate)
    if a.json:
        print(json.dumps(r))
    else:
        print(json.dumps(r, indent=1))
    return 0 if r.get("ok") else 1


if __name__ == "__main__":
    sys.exit(main())
