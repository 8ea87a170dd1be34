"""Issue 6, item 2: killed workers lose nothing.

Three gait servers and a sweep manager (request_timeout_s 5 s), each its own process. The sweep
runs once undisturbed; then again into a new bag while one server is SIGKILLed with a request in
flight and another is SIGSTOPped (a server that never answers). The killed server's request and
the stopped one's are given to the remaining server; the second bag holds every shape exactly
once with the same numbers as the undisturbed run and as the core computes them in this process.

How the test makes sure each victim holds a request (no race with the solver): the manager hands
a ready point to the idle server first in name order, so a server that is frozen (SIGSTOP) gets
the next point that becomes ready if it is not busy already, and can never answer it. gait_0 is
frozen first; once two more results have arrived (so a point was released and handed out since),
it is SIGKILLed. Then gait_1 is frozen the same way; SIGCONT wakes it after the sweep, and its
late answer must not be recorded.
"""
from __future__ import annotations

import os
import re
import signal

import pytest

from relutil import CHAIN_RA, CHAIN_RB, assert_same_results, chain_reference, wait_for
from test_sweep_manager import Sweep, rosbags_gaits

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

TIMEOUT_S = 5.0


def test_killed_and_stopped_gait_servers_lose_nothing(procs, ros, tmp_path):
    from action_msgs.msg import GoalStatus
    from rollover import bags
    from rollover_interfaces.msg import FootShape
    from rollover_interfaces.srv import FindGait

    servers = [procs.module(f"gait_{i}", "rollover_ros.gait_server", "--index", str(i)) for i in range(3)]
    procs.module("sweep", "rollover_ros.sweep_manager", "--ros-args", "-p", f"request_timeout_s:={TIMEOUT_S}")
    clients = [ros.node.create_client(FindGait, f"/rollover/gait_{i}/find_gait") for i in range(3)]
    ros.spin_until(lambda: all(c.service_is_ready() for c in clients), 40, "three gait servers")
    try:
        # the undisturbed run
        ref = Sweep(ros, CHAIN_RA, CHAIN_RB, tmp_path / "undisturbed")
        wrapped = ref.wait()
        assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
        undisturbed = bags.read_gaits(tmp_path / "undisturbed")
        assert_same_results(undisturbed, chain_reference(), what="undisturbed ROS run vs the core")

        # the disturbed run
        bag = tmp_path / "disturbed"
        sweep = Sweep(ros, CHAIN_RA, CHAIN_RB, bag)
        sweep.wait_feedback(3)
        assert not sweep.result_future.done(), "the sweep ended before any failure was injected"
        os.kill(servers[0].pid, signal.SIGSTOP)
        n = len(sweep.feedback)
        sweep.wait_feedback(n + 2)            # points were released and handed out since: gait_0 holds one
        assert not sweep.result_future.done()
        os.kill(servers[0].pid, signal.SIGKILL)
        servers[0].wait(timeout=10)
        procs.killed = True                   # teardown runs `fastdds shm clean`
        os.kill(servers[1].pid, signal.SIGSTOP)
        wrapped = sweep.wait(timeout=120)
        assert wrapped.status == GoalStatus.STATUS_SUCCEEDED
        res = wrapped.result
        assert res.total == len(CHAIN_RA) and res.skipped == 0 and sum(res.count_by_status) == res.total

        # the stopped server wakes up; its late answer is dropped, and it serves again
        os.kill(servers[1].pid, signal.SIGCONT)
        again = ros.result(clients[1].call_async(FindGait.Request(foot=FootShape(ra=0.363, rb=0.363))), 60).result
        assert again.found and servers[1].poll() is None

        rows = bags.read_gaits(bag)
        assert len(rows) == len(CHAIN_RA)                        # each shape exactly once ...
        assert_same_results(rows, undisturbed, what="disturbed vs undisturbed run")   # ... same numbers
        assert len(rosbags_gaits(bag)) == len(CHAIN_RA)          # and rosbags reads it

        log = wait_for(lambda: (t := procs.log("sweep")) and "results per server" in t.split("sweep of")[-1] and t,
                       10, "the manager's per-server tally")
        retried = {m.group(1): m.group(2) for m in re.finditer(
            r"/rollover/(gait_\d)/find_gait: (no answer within 5 s, marked bad|the service disappeared); point", log)}
        assert set(retried) == {"gait_0", "gait_1"}, log[-3000:]
        tally = dict(re.findall(r"/rollover/(gait_\d)/find_gait: (\d+)", log.split("results per server:")[-1]))
        assert int(tally["gait_2"]) > 0 and sum(int(v) for v in tally.values()) == len(CHAIN_RA), tally
        print(f"\nfailures injected: SIGKILL gait_0 and SIGSTOP gait_1 mid-sweep; requests retried: "
              f"{retried}; per server: {tally}; results lost: 0 of {len(CHAIN_RA)}")
    finally:
        for p in servers[:2]:                 # a stopped process would ignore the teardown's SIGINT
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
