"""Issue 6, item 3: a killed sweep manager loses nothing that it had reported done.

Two gait servers and a sweep manager; the manager is SIGKILLed after N feedback messages. The bag
it leaves (an MCAP file without its footer, a stale metadata.yaml) holds every result that
feedback reported, readable as it is by `rollover.bags.read_gaits` and, after `rollover bag
repair`, by rosbags; the numbers are the core's. The goal sent again to a new manager resumes
the bag and completes it with each shape exactly once. A bag whose metadata.yaml was deleted is
repaired by `rollover bag repair BAG` (exit 0) and then read by rosbags.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from relutil import CHAIN_RA, CHAIN_RB, assert_same_results, by_key, chain_reference, key
from test_sweep_manager import Sweep, rosbags_gaits, wait_for_action_node

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

N_REPORTED = 5
ROLLOVER = [sys.executable, "-m", "rollover.cli"]


def repair(bag: Path) -> subprocess.CompletedProcess:
    r = subprocess.run([*ROLLOVER, "bag", "repair", str(bag)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    return r


def test_killed_manager_loses_nothing_reported(procs, ros, tmp_path):
    from action_msgs.msg import GoalStatus
    from rollover import bags
    from rollover_interfaces.srv import FindGait

    for i in range(2):
        procs.module(f"gait_{i}", "rollover_ros.gait_server", "--index", str(i))
    manager = procs.module("sweep_1", "rollover_ros.sweep_manager", "--name", "rollover_sweep")
    clients = [ros.node.create_client(FindGait, f"/rollover/gait_{i}/find_gait") for i in range(2)]
    ros.spin_until(lambda: all(c.service_is_ready() for c in clients), 40, "both gait servers")
    reference = chain_reference()
    want = by_key(reference)
    bag = tmp_path / "killed"

    sweep = Sweep(ros, CHAIN_RA, CHAIN_RB, bag)
    sweep.wait_feedback(N_REPORTED)
    procs.kill(manager)                                   # SIGKILL: no chance to close the bag
    assert not sweep.result_future.done(), "the sweep ended before the manager was killed"
    reported = {(round(f.current.ra, 12), round(f.current.rb, 12), round(f.current_slope, 12))
                for f in sweep.feedback}
    assert len(reported) == len(sweep.feedback) >= N_REPORTED     # one feedback per recorded shape
    sweep.client.destroy()

    # as the kill left it: the project's reader reads up to the last complete message
    rows = bags.read_gaits(bag)
    got = by_key(rows)                                    # no shape twice
    assert reported <= set(got), f"reported but not in the bag: {reported - set(got)}"
    assert_same_results(rows, [want[k] for k in got], what="bag of the killed manager vs the core")

    # `rollover bag repair`: then rosbags reads it too, the same messages; also a copy of it
    # whose metadata.yaml was deleted as well
    no_meta = tmp_path / "killed_without_metadata"
    shutil.copytree(bag, no_meta)
    (no_meta / "metadata.yaml").unlink(missing_ok=True)
    for b in (bag, no_meta):
        out = repair(b)
        assert (b / "metadata.yaml").exists(), out.stdout
        msgs = rosbags_gaits(b)
        assert len(msgs) == len(rows)
        assert {(round(m.foot.ra, 12), round(m.foot.rb, 12), round(m.params.slope, 12)) for m in msgs} == set(got)
        assert_same_results(bags.read_gaits(b), rows, tol=0.0, what=f"{b.name} repaired vs as left")

    # the goal again, to a new manager: resumes, skips what is done, completes each shape once
    procs.module("sweep_2", "rollover_ros.sweep_manager", "--name", "rollover_sweep_2")
    wait_for_action_node(ros, "rollover_sweep_2")
    again = Sweep(ros, CHAIN_RA, CHAIN_RB, bag)
    wrapped = again.wait(timeout=120)
    assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
    res = wrapped.result
    assert res.total == len(CHAIN_RA) and res.skipped == len(rows) and sum(res.count_by_status) == res.total
    final = bags.read_gaits(bag)
    assert len(final) == len(CHAIN_RA)
    assert_same_results(final, reference, what="resumed bag vs the core")
    assert len(rosbags_gaits(bag)) == len(CHAIN_RA)

    # a complete bag that lost its metadata.yaml
    (bag / "metadata.yaml").unlink()
    repair(bag)
    msgs = rosbags_gaits(bag)
    assert sorted(key({"ra": m.foot.ra, "rb": m.foot.rb, "slope": m.params.slope}) for m in msgs) == sorted(want)
    print(f"\nfailures injected: SIGKILL of the sweep manager after {len(sweep.feedback)} feedback messages; "
          f"{len(rows)} results on disk, {len(reported)} reported, 0 lost; resumed to {len(final)}")
