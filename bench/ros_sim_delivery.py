"""rollover_sim unpaced with a KEEP_ALL subscriber in another process that takes every message
(tests/ros/probe.py): simulated seconds per wall second, and whether anything was lost.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python bench/ros_sim_delivery.py [--steps 20]
        [--markers 30] [--clock 100] [--json]

The node runs with real_time_factor 0, rate_hz 1000, wait_for_subscribers 1; the probe subscribes
to joint_states, both grf, energy, events, markers and /clock (RELIABLE, KEEP_ALL) and reads them
with take_message in a tight loop. Throughput = simulated seconds spanned by the joint_states
stamps / wall seconds between their first and last arrival. Lost = stamp gaps over 1.5 periods
(the sampling grid restarts at each step, so 0.5-1.5 periods is normal) plus count mismatches
between joint_states and the other 1 kHz topics.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import random
import signal
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
TOPICS = {
    "/walker/joint_states": "sensor_msgs/msg/JointState",
    "/walker/grf/left": "geometry_msgs/msg/WrenchStamped",
    "/walker/grf/right": "geometry_msgs/msg/WrenchStamped",
    "/walker/energy": "rollover_interfaces/msg/WalkerEnergy",
    "/walker/events": "rollover_interfaces/msg/GaitEvent",
    "/walker/markers": "visualization_msgs/msg/MarkerArray",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def measure(steps: int, markers: float, clock: float) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(61, 99)))
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "rec.pkl"
        probe = subprocess.Popen([PY, str(ROOT / "tests/ros/probe.py"), "--out", str(out), "--idle", "2",
                                  "--max-time", "300", *sum((["--topic", f"{k}={v}"] for k, v in TOPICS.items()), [])],
                                 env=env)
        sim = subprocess.Popen([PY, "-m", "rollover_ros.sim_node", "--ros-args", "-p", "real_time_factor:=0.0",
                                "-p", f"steps:={steps}", "-p", "wait_for_subscribers:=1",
                                "-p", f"marker_rate_hz:={markers}", "-p", f"clock_rate_hz:={clock}"],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            probe.wait(timeout=320)
        finally:
            sim.send_signal(signal.SIGINT)
            try:
                sim.wait(timeout=20)
            except subprocess.TimeoutExpired:
                sim.kill()
        with open(out, "rb") as f:
            rec = pickle.load(f)
    js = rec["/walker/joint_states"]
    stamps = [a + b * 1e-9 for a, b in (struct.unpack_from("<iI", m, 4) for _, m in js)]
    sim_s = stamps[-1] - stamps[0]
    wall_s = (js[-1][0] - js[0][0]) / 1e9
    gaps = sum(1 for a, b in zip(stamps, stamps[1:]) if b - a > 1.5e-3 + 1e-9)
    counts = rec["_meta"]["counts"]
    lost = gaps + sum(abs(counts[t] - counts["/walker/joint_states"]) for t in list(TOPICS)[1:4])
    return {"sim_s": round(sim_s, 3), "wall_s": round(wall_s, 3), "sim_s_per_wall_s": round(sim_s / wall_s, 2),
            "messages": sum(counts.values()), "counts": counts, "lost": lost,
            "markers_hz": markers, "clock_hz": clock, "steps": steps}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--markers", type=float, default=30.0)
    ap.add_argument("--clock", type=float, default=100.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    r = measure(a.steps, a.markers, a.clock)
    print(json.dumps(r) if a.json else json.dumps(r, indent=1))
    return 0 if r["lost"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
