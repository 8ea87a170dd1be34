"""rollover_sweep: the RunSweep action server at /rollover/run_sweep.

    rollover-sweep-manager [--ros-args -p servers:="['/rollover/gait_0/find_gait']" ...]

For a goal (ra grid x rb grid x slopes, biped parameters, bag path) it spreads the grid points
over the gait servers in the order of the core's sweep scheduler (`rollover.sweep.plan` and
`Scheduler`: the point nearest the nominal foot first, then each point once a grid neighbour of
it is solved) and records every GaitResult into a rosbag2-layout MCAP bag
(`rollover.bags.BagWriter`) the moment it arrives.

- Servers: the `servers` parameter (service names), or, when it is empty, every service named
  /rollover/gait_*/find_gait of type FindGait (looked up again every second, so servers may come
  and go during a sweep). One request in flight per server.
- Warm start (parameter `warm_start`: auto | always | never, default auto; auto = always): each
  request carries the solved neighbour's fixed point with that neighbour's foot and slope
  (FindGait's guess_is_gait), and the server follows that gait to the requested shape by
  continuation, as `rollover sweep` does in-process, so both stay on the same gait branch. (Newton
  alone from a neighbour 0.083 m away found, at (0.363, 0.28), an unstable gait, |lambda| = 4.7,
  beside the stable one, |lambda| = 0.43, that continuation follows.) `never` sends no guess:
  each server then continues from the nearest gait it has solved itself.
- Timeouts: a request unanswered after `request_timeout_s` (60 s) marks its server bad for
  `bad_server_cooldown_s` (300 s) and goes back to the queue for another server; a server whose
  service disappears (a killed process, once DDS notices) loses its request the same way. A late
  answer from a server that was given up on is ignored, so every point is recorded exactly once.
- Resume: if the bag exists, it is continued (`BagWriter(resume=True)`: repaired, a new file
  appended); points already in it with a status other than CANCELLED are skipped (counted in
  `skipped`) and the scheduler starts from them. A bag holding results for other biped
  parameters is refused (the goal aborts), and so is a bag another writer holds open.
- Shutdown (SIGINT/SIGTERM) during a sweep: dispatching stops, the bag is closed, the goal is
  aborted; running the goal again resumes.
- Feedback after every recorded point: done (recorded + skipped), total, the shape and slope just
  recorded, stable so far. A result is in the bag (flushed and fsynced) before its feedback is
  published, so after a SIGKILL the bag is readable up to the last point reported.
- Cancel: dispatching stops, in-flight answers are dropped, the bag is closed (complete and
  readable), the goal ends CANCELED with the counts so far.
- Result: bag_path (absolute), total, found, stable, failed, skipped, and count_by_status[s] over
  all points of the goal (skipped ones counted by their recorded status); the array has a slot
  for every core status (12: GaitResult's 11 and the core's SWING_FELL_BACK = 11).

One goal at a time; a second goal while one runs is rejected, and so are goals with empty,
repeated or non-finite grids, a grid point with invalid parameters (e.g. ra above the leg
length: the core's `plan` validates every point before any work) or invalid biped parameters
(the reason is logged; RunSweep.Result has no message field).
"""
from __future__ import annotations

import argparse
import math
import re
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from rollover_interfaces.action import RunSweep
from rollover_interfaces.msg import FootShape
from rollover_interfaces.srv import FindGait

from rollover import bags
from rollover.errors import ParameterError, Status
from rollover.params import NOMINAL, Params
from rollover.records import gait_from_row
from rollover.sweep import Scheduler, key_of, plan

from . import _node
from .convert import N_STATUS, BIPED_FIELDS, biped_params_dict, foot_to_msg, params_from_msg, params_to_msg

SERVICE_RE = re.compile(r"^/rollover/gait_[^/]+/find_gait$")
SERVICE_TYPE = "rollover_interfaces/srv/FindGait"
POLL_S = 0.02
DISCOVERY_S = 1.0
VANISHED_S = 1.0        # a server whose service has been gone this long loses its request
DEFAULTS: dict[str, Any] = {
    "servers": [""],
    "request_timeout_s": 60.0,
    "bad_server_cooldown_s": 300.0,
    "default_bag_path": "out/sweep",
    "tolerance": 0.0,
    "max_iterations": 0,
    "warm_start": "auto",
}


class GoalError(Exception):
    """A goal that cannot be run (reason in the message)."""


def check_settings(v: dict[str, Any]) -> dict[str, Any]:
    raw = v["servers"]
    if raw is None:
        raw = []
    if isinstance(raw, (str, bytes)) or not isinstance(raw, (list, tuple)):
        raise ParameterError(f"servers must be a list of service names, got {raw!r}")
    servers = [s for s in raw if s]
    for s in servers:
        if not isinstance(s, str) or not s.startswith("/"):
            raise ParameterError(f"servers must be absolute service names, got {s!r}")
    out = {"servers": servers}
    for name, lo, hi in (("request_timeout_s", 0.05, 86400.0), ("bad_server_cooldown_s", 0.0, 86400.0),
                         ("tolerance", 0.0, 1e-3)):
        val = v[name]
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not lo <= float(val) <= hi:
            raise ParameterError(f"{name} must be a number in [{lo:g}, {hi:g}], got {val!r}")
        out[name] = float(val)
    mi = v["max_iterations"]
    if isinstance(mi, bool) or not isinstance(mi, int) or not 0 <= mi <= 100000:
        raise ParameterError(f"max_iterations must be an integer in [0, 100000], got {mi!r}")
    out["max_iterations"] = int(mi)
    ws = v["warm_start"]
    ws = {True: "always", False: "never"}.get(ws, ws) if isinstance(ws, bool) else ws
    if ws not in ("auto", "always", "never"):
        raise ParameterError(f"warm_start must be auto, always or never, got {v['warm_start']!r}")
    out["warm_start"] = ws
    if not isinstance(v["default_bag_path"], str) or not v["default_bag_path"]:
        raise ParameterError("default_bag_path must be a non-empty path")
    out["default_bag_path"] = v["default_bag_path"]
    return out


class _Server:
    def __init__(self, name: str, client: Any) -> None:
        self.name = name
        self.client = client
        self.inflight: tuple | None = None     # (key, future, t_sent)
        self.answered = 0                      # results recorded from this server in this goal
        self.bad_until = 0.0
        self.gone_since: float | None = None


class _Run:
    """The state of one goal (owned by the thread running it): the core's Scheduler decides which
    point goes next and from which solved neighbour; this adds the bag and the tallies."""

    def __init__(self, tasks: list, base: Params, writer: bags.BagWriter, done_rows: dict) -> None:
        keys = {t.key for t in tasks}
        done_rows = {k: r for k, r in done_rows.items() if k in keys}
        self.sched = Scheduler(tasks, base, {k: gait_from_row(r, base) for k, r in done_rows.items()})
        self.base = base
        self.writer = writer
        self.total = len(tasks)
        self.rows: dict[tuple, dict] = {}      # key -> flat row (bags.flatten_gait) of every point done
        self.found = self.stable = 0
        self.counts = [0] * N_STATUS
        for k, r in done_rows.items():
            self.add(k, r)
        self.skipped = len(done_rows)

    def add(self, key: tuple, row: dict) -> None:
        self.rows[key] = row
        self.counts[_slot(row.get("status", Status.INTERNAL_ERROR))] += 1
        self.found += bool(row.get("found"))
        self.stable += bool(row.get("stable"))

    @property
    def done(self) -> int:
        return len(self.rows)

    def complete(self) -> bool:
        return self.sched.finished

    def tally(self) -> tuple[int, int, list[int]]:
        return self.found, self.stable, list(self.counts)


def _slot(status: int) -> int:
    return int(status) if 0 <= int(status) < N_STATUS else int(Status.INTERNAL_ERROR)


class SweepManager(Node):
    def __init__(self, node_name: str = "rollover_sweep") -> None:
        super().__init__(node_name, namespace="/rollover")
        for name, default in DEFAULTS.items():
            self.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))
        self.settings = check_settings({n: self.get_parameter(n).value for n in DEFAULTS})
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._busy = threading.Lock()
        self._stopping = threading.Event()
        self._clients_group = ReentrantCallbackGroup()
        self.servers: dict[str, _Server] = {}
        self._last_discovery = 0.0
        self.action = ActionServer(self, RunSweep, "/rollover/run_sweep", self._execute,
                                   goal_callback=self._on_goal, cancel_callback=lambda gh: CancelResponse.ACCEPT,
                                   callback_group=ReentrantCallbackGroup())
        self._discovery_group = MutuallyExclusiveCallbackGroup()
        self.get_logger().info("RunSweep action at /rollover/run_sweep")

    def _info(self, text: str) -> None:
        """Log, also while shutting down (when rosout is gone with the context)."""
        if self.context.ok():
            self.get_logger().info(text)
        else:
            print(f"[INFO] [{self.get_name()}]: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """Shutting down (SIGINT/SIGTERM): stop a running sweep, let it close its bag, then go."""
        self._stopping.set()
        if self._busy.acquire(timeout=10.0):
            self._busy.release()
        self.action.destroy()

    # --- parameters ------------------------------------------------------------------------

    def _on_set_parameters(self, params) -> SetParametersResult:
        v = {n: self.get_parameter(n).value for n in DEFAULTS}
        for p in params:
            if p.name not in DEFAULTS:
                return SetParametersResult(successful=False, reason=f"unknown parameter {p.name}")
            if p.type_ == Parameter.Type.NOT_SET:   # would undeclare it: every later change would fail
                return SetParametersResult(successful=False, reason=f"{p.name} cannot be unset")
            v[p.name] = p.value
        try:
            self.settings = check_settings(v)
        except ParameterError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    # --- goals -----------------------------------------------------------------------------

    def _on_goal(self, goal: RunSweep.Goal) -> GoalResponse:
        try:
            self._check_goal(goal)
        except GoalError as e:
            self.get_logger().error(f"goal rejected: {e}")
            return GoalResponse.REJECT
        if self._busy.locked():
            self.get_logger().error("goal rejected: a sweep is already running")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    @staticmethod
    def _base(goal: RunSweep.Goal):
        biped = {f: getattr(goal.params, f) for f in BIPED_FIELDS}
        biped["use_defaults"] = goal.params.use_defaults
        if len(goal.slopes):
            biped["slope"] = 0.0     # the grid's slopes replace it
        return params_from_msg({"ra": NOMINAL.ra, "rb": NOMINAL.rb}, biped)

    def _check_goal(self, goal: RunSweep.Goal) -> None:
        ra, rb, sl = list(goal.ra_values), list(goal.rb_values), list(goal.slopes)
        if not ra or not rb:
            raise GoalError("ra_values and rb_values must not be empty")
        if not all(math.isfinite(v) for v in ra + rb + sl):
            raise GoalError("the grids must hold finite numbers")
        if len(ra) * len(rb) * max(1, len(sl)) > 1_000_000:
            raise GoalError("at most 1e6 points per sweep")
        try:
            base = self._base(goal)
        except ParameterError as e:
            raise GoalError(f"invalid biped parameters: {e}") from None
        try:
            plan(ra, rb, sl or [base.slope], base)
        except ParameterError as e:
            raise GoalError(f"invalid grid: {e}") from None

    def _bag_path(self, goal: RunSweep.Goal) -> Path:
        return Path(goal.bag_path or self.settings["default_bag_path"]).expanduser().resolve()

    def _execute(self, goal_handle) -> RunSweep.Result:
        if not self._busy.acquire(blocking=False):
            goal_handle.abort()
            return RunSweep.Result()
        try:
            return self._run(goal_handle)
        except Exception as e:  # noqa: BLE001 - a failed goal must not take the node down
            self._info(f"sweep failed: {type(e).__name__}: {e}")
            try:
                goal_handle.abort()
            except Exception:  # noqa: BLE001 - the context may be gone (shutting down)
                pass
            return RunSweep.Result(count_by_status=[0] * N_STATUS)
        finally:
            self._busy.release()

    def _run(self, goal_handle) -> RunSweep.Result:
        goal: RunSweep.Goal = goal_handle.request
        base = self._base(goal)
        slopes = list(goal.slopes) or [base.slope]
        tasks = plan(list(goal.ra_values), list(goal.rb_values), slopes, base)
        path = self._bag_path(goal)
        expected = biped_params_dict(base)
        done_rows: dict[tuple, dict] = {}
        info = {"ra_values": list(goal.ra_values), "rb_values": list(goal.rb_values), "slopes": slopes,
                "params": {k: v for k, v in expected.items() if k != "slope"}}
        resume = path.exists()
        if resume:
            for row in bags.read_gaits(path):
                if row.get("status") == Status.CANCELLED:
                    continue
                mismatch = [f for f in BIPED_FIELDS if f != "slope" and not _close(row.get(f), expected[f])]
                if mismatch:
                    self.get_logger().error(f"bag {path} holds results for other biped parameters "
                                            f"({', '.join(mismatch)}); use another bag_path")
                    goal_handle.abort()
                    return self._result(path, None, len(tasks))
                done_rows[key_of(row["ra"], row["rb"], row["slope"])] = row
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = bags.BagWriter(path, resume=resume, metadata={"rollover_sweep": "RunSweep"})
        run = None
        for srv in self.servers.values():
            srv.answered = 0
        try:
            writer.write_sweep_info(info)
            run = _Run(tasks, base, writer, done_rows)
            self.get_logger().info(f"sweep of {run.total} points into {path}"
                                   + (f" (resuming: {run.skipped} already done)" if resume else ""))
            cancelled = self._loop(run, goal_handle)
        finally:
            self._drop_inflight(run)
            writer.close()
        result = self._result(path, run, len(tasks))
        if self._stopping.is_set():
            self._info(f"shutting down: sweep stopped after {run.done} of {run.total} points; "
                                   f"the bag {path} is closed (run the goal again to resume)")
            try:
                goal_handle.abort()
            except Exception:  # noqa: BLE001 - the action server may be going away
                pass
            return result
        if cancelled:
            goal_handle.canceled()
            self.get_logger().info(f"sweep cancelled after {run.done} of {run.total} points")
        else:
            goal_handle.succeed()
            self.get_logger().info(f"sweep done: {run.done} points ({run.skipped} skipped), "
                                   f"{result.found} found, {result.stable} stable")
        per = ", ".join(f"{s.name}: {s.answered}" for s in sorted(self.servers.values(), key=lambda s: s.name))
        self._info(f"results per server: {per or 'none'}")
        return result

    def _result(self, path: Path, run: _Run | None, total: int) -> RunSweep.Result:
        r = RunSweep.Result(bag_path=str(path), total=int(total))
        if run is None:
            r.count_by_status = [0] * N_STATUS
            return r
        found, stable, counts = run.tally()
        r.found, r.stable = int(found), int(stable)
        r.skipped = int(run.skipped)
        r.failed = int(run.done - found)
        r.count_by_status = [int(c) for c in counts]
        return r

    # --- the dispatch loop -----------------------------------------------------------------

    def _loop(self, run: _Run, goal_handle) -> bool:
        """Until every point is recorded (False) or the goal is cancelled (True)."""
        warned = 0.0
        while not run.complete():
            if not self.context.ok():      # SIGINT/SIGTERM shut the context down before close() runs
                self._stopping.set()
            if goal_handle.is_cancel_requested or self._stopping.is_set():
                return True
            if not goal_handle.is_active:
                return True
            now = time.monotonic()
            try:
                if now - self._last_discovery > DISCOVERY_S or not self.servers:
                    self._discover()
                self._collect(run, goal_handle, now)
                self._dispatch(run, now)
            except Exception:  # noqa: BLE001 - rclpy calls fail once the context is shut down
                if self.context.ok():
                    raise
                self._stopping.set()
                return True
            if not self.servers and now - warned > 10.0:
                warned = now
                self.get_logger().warning("no gait servers (/rollover/gait_*/find_gait) found; waiting")
            time.sleep(POLL_S)
        return False

    def _discover(self) -> None:
        self._last_discovery = time.monotonic()
        names = self.settings["servers"]
        if not names:
            names = sorted(n for n, types in self.get_service_names_and_types()
                           if SERVICE_RE.match(n) and SERVICE_TYPE in types)
        for n in names:
            if n not in self.servers:
                self.servers[n] = _Server(n, self.create_client(FindGait, n, callback_group=self._clients_group))
                self.get_logger().info(f"gait server {n}")

    def _requeue(self, run: _Run, srv: _Server, why: str) -> None:
        key, fut, _ = srv.inflight
        srv.inflight = None
        try:
            srv.client.remove_pending_request(fut)
        except Exception:  # noqa: BLE001 - already gone
            pass
        if key not in run.rows:
            run.sched.requeue(key)
            self.get_logger().warning(f"{srv.name}: {why}; point {key} goes to another server")

    def _collect(self, run: _Run, goal_handle, now: float) -> None:
        timeout = self.settings["request_timeout_s"]
        for srv in list(self.servers.values()):
            if srv.inflight is None:
                continue
            key, fut, t_sent = srv.inflight
            if fut.done():
                srv.inflight = None
                try:
                    res = fut.result().result
                except Exception as e:  # noqa: BLE001
                    run.sched.requeue(key)
                    self.get_logger().warning(f"{srv.name}: request failed ({e}); requeued")
                    continue
                if key in run.rows:
                    continue
                self._record(run, goal_handle, key, bags.to_plain(bags.GAIT_TYPE, res))
                srv.answered += 1
                continue
            if now - t_sent > timeout:
                srv.bad_until = now + self.settings["bad_server_cooldown_s"]
                self._requeue(run, srv, f"no answer within {timeout:g} s, marked bad")
                continue
            if not srv.client.service_is_ready():
                srv.gone_since = srv.gone_since or now
                if now - srv.gone_since > VANISHED_S:
                    self._requeue(run, srv, "the service disappeared")
            else:
                srv.gone_since = None

    def _dispatch(self, run: _Run, now: float) -> None:
        for srv in sorted(self.servers.values(), key=lambda s: s.name):
            if srv.inflight is not None or srv.bad_until > now:
                continue
            if not srv.client.service_is_ready():
                continue
            srv.gone_since = None
            item = run.sched.next()
            if item is None:
                return
            task, start = item
            req = FindGait.Request()
            req.foot, req.params = foot_to_msg(task.params), params_to_msg(task.params)
            warm = start is not None and self.settings["warm_start"] != "never"
            req.use_guess = warm
            guess = np.asarray(start[1], dtype=float) if warm else np.zeros(8)
            req.initial_guess = np.array([float(v) for v in guess])
            if warm:    # the neighbour's gait: the server follows it here by continuation
                req.guess_is_gait = True
                req.guess_foot = foot_to_msg(start[0])
                req.guess_slope = float(start[0].slope)
                if start[2] is not None:
                    req.guess_jacobian = [float(v) for v in np.asarray(start[2], dtype=float).ravel()]
            req.tolerance = float(self.settings["tolerance"])
            req.max_iterations = int(self.settings["max_iterations"])
            srv.inflight = (task.key, srv.client.call_async(req), now)

    def _record(self, run: _Run, goal_handle, key: tuple, result: dict) -> None:
        """Write one GaitResult (dict) to the bag, then tell the scheduler and publish feedback."""
        result = dict(result)
        stamp = time.time_ns()
        result["header"] = {"stamp": {"sec": stamp // 1_000_000_000, "nanosec": stamp % 1_000_000_000},
                            "frame_id": ""}
        run.writer.write(bags.GAIT_TOPIC, bags.GAIT_TYPE, result, stamp)
        row = bags.flatten_gait(result, stamp)
        run.add(key, row)
        run.sched.complete(key, gait_from_row(row, run.base))
        fb = RunSweep.Feedback(done=int(run.done), total=int(run.total),
                               current=FootShape(ra=float(row["ra"]), rb=float(row["rb"])),
                               current_slope=float(row["slope"]), stable_so_far=int(run.stable))
        goal_handle.publish_feedback(fb)

    def _drop_inflight(self, run: _Run | None) -> None:
        for srv in self.servers.values():
            if srv.inflight is not None:
                try:
                    srv.client.remove_pending_request(srv.inflight[1])
                except Exception:  # noqa: BLE001
                    pass
                srv.inflight = None


def _close(a: Any, b: float) -> bool:
    try:
        a = float(a)
    except (TypeError, ValueError):
        return False
    return abs(a - b) <= 1e-12 * max(1.0, abs(b))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rollover-sweep-manager", description="RunSweep action server.")
    p.add_argument("--name", default="rollover_sweep", help="node name (rollover_sweep), namespace /rollover")
    return p


def main(argv: list[str] | None = None) -> int:
    return _node.run("rollover-sweep-manager", lambda a: SweepManager(a.name), build_parser(), argv,
                     executor_factory=lambda: MultiThreadedExecutor(num_threads=4))


if __name__ == "__main__":
    raise SystemExit(main())
