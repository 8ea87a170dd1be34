"""`rollover simulate --out BAG`: a Trajectory written as the simulator node's topics into a
rosbag2-layout MCAP bag (see walker_msgs for topics, types and frames)."""
from __future__ import annotations

import json
import pathlib

from .bags import BagWriter
from .simulate import Trajectory
from .walker_msgs import trajectory_messages

SIM_INFO_TOPIC = "/rollover/sim_info"


def write_trajectory(tr: Trajectory, path: pathlib.Path, rate_hz: float = 1000.0) -> pathlib.Path:
    info = {"params": tr.params.as_dict(), "rate_hz": rate_hz, "status": tr.status.name.lower(), "message": tr.message,
            "steps": len(tr.steps), "step_lengths_m": tr.step_lengths}
    with BagWriter(path, metadata={"rollover_simulation": json.dumps(info)}, sync_every_s=1.0) as bag:
        bag.write(SIM_INFO_TOPIC, "std_msgs/msg/String", {"data": json.dumps(info)}, 0)
        for topic, type_name, t, msg in trajectory_messages(tr, rate_hz):
            bag.write(topic, type_name, msg, int(round(t * 1e9)))
    return path
