"""rollover_gait_server: the core's gait search as the FindGait service.

    rollover-gait-server [--index I | --name NAME] [--ros-args ...]

Node `gait_<I>` (or NAME) in namespace /rollover, serving `/rollover/gait_<I>/find_gait`
(rollover_interfaces/srv/FindGait). ROS 2 does not balance requests between servers of one name,
so every instance has its own; the sweep manager finds them all by that pattern.

Every request gets a response, never an exception:
- invalid input (NaN, inf, negative or unphysical values, an uphill slope, radii longer than the
  leg, a non-finite initial guess, a negative or non-finite tolerance, a tolerance above 1e-3)
  -> STATUS_INVALID_REQUEST with the reason in `message`;
- a gait that does not exist or is not found -> found = false with the core's status and reason;
- an unexpected exception -> STATUS_INTERNAL_ERROR with its text; the server keeps serving.

Bounded work: max_iterations is clamped to the parameter `max_iterations_cap` (200; 0 in the
request = the core's default, 40), the tolerance is raised to at least `min_tolerance` (1e-12;
0 = the core's default 1e-9), and a search that runs longer than `time_limit_s` (30 s) is
stopped and answered with STATUS_NO_CONVERGENCE ("time budget ... exhausted"; the core's
`time_budget_s`, checked between Newton iterations). A clamp is noted in the result's message. A request without a guess is solved by continuation from the
nominal gait and can take a few seconds; with a guess from a neighbouring shape it takes ~0.1 s.
Requests are served one at a time (single-threaded executor), in arrival order. A cold request
(no guess) continues from the nearest gait this server has solved before (the core's atlas), so
its answer agrees with a fresh process's to the tolerance, not to the bit (the nominal foot's
answer is identical).
"""
from __future__ import annotations

import argparse
import math

import numpy as np
import time
from typing import Any

from rclpy.node import Node
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

from rollover_interfaces.msg import GaitResult
from rollover_interfaces.srv import FindGait

from rollover import gait as gaitmod
from rollover.errors import ParameterError, Status

from . import _node
from .convert import fill_result, gait_to_dict, params_from_msg, rejected_dict, state_vector

MAX_TOLERANCE = 1e-3
DEFAULTS = {"max_iterations_cap": 200, "min_tolerance": 1e-12, "time_limit_s": 30.0}


class RequestError(ValueError):
    """A request field is invalid (-> STATUS_INVALID_REQUEST)."""


def solve_request(req: Any, max_iterations_cap: int = 200, min_tolerance: float = 1e-12,
                  time_limit_s: float = 30.0, should_stop: Any = None) -> dict[str, Any]:
    """FindGait.Request -> GaitResult dict. Raises nothing for bad input (it becomes the status);
    only unexpected errors propagate (the caller turns them into STATUS_INTERNAL_ERROR)."""
    notes: list[str] = []
    try:
        params = params_from_msg(req.foot, req.params)
        tol = float(req.tolerance)
        if not math.isfinite(tol) or tol < 0:
            raise RequestError(f"tolerance must be a finite number >= 0 (0 = default {gaitmod.TOL:g}), got {tol}")
        if tol > MAX_TOLERANCE:
            raise RequestError(f"tolerance must be at most {MAX_TOLERANCE:g}, got {tol:g}")
        if tol == 0:
            tol = gaitmod.TOL
        elif tol < min_tolerance:
            notes.append(f"tolerance raised from {tol:g} to {min_tolerance:g}")
            tol = min_tolerance
        max_iter = int(req.max_iterations)
        if max_iter < 0:
            raise RequestError(f"max_iterations must be >= 0, got {max_iter}")
        if max_iter == 0:
            max_iter = gaitmod.MAX_ITER
        elif max_iter > max_iterations_cap:
            notes.append(f"max_iterations clamped from {max_iter} to {max_iterations_cap}")
            max_iter = max_iterations_cap
        guess = guess_params = guess_jacobian = None
        if req.use_guess:
            guess = state_vector(list(req.initial_guess), "initial_guess")
            if req.guess_is_gait:       # the fixed point of a solved neighbour: continue from it
                guess_params = params_from_msg(req.guess_foot, req.params).replace(slope=float(req.guess_slope))
                jac = np.asarray(list(req.guess_jacobian), dtype=float)
                if jac.size not in (0, 64) or not np.all(np.isfinite(jac)):
                    raise RequestError(f"guess_jacobian must be empty or 64 finite numbers, got {jac.size}")
                guess_jacobian = jac.reshape(8, 8) if jac.size else None
    except (ParameterError, RequestError, ValueError, TypeError, OverflowError) as e:
        return rejected_dict(req.foot, req.params, Status.INVALID_REQUEST, str(e))

    g = gaitmod.find_gait(params, guess=guess, tol=tol, max_iter=max_iter, time_budget_s=time_limit_s,
                          guess_params=guess_params, guess_jacobian=guess_jacobian, should_stop=should_stop)
    d = gait_to_dict(g)
    if notes:
        d["message"] = f"{d['message']} ({'; '.join(notes)})"
    return d


class GaitServer(Node):
    def __init__(self, node_name: str) -> None:
        super().__init__(node_name, namespace="/rollover")
        for name, default in DEFAULTS.items():
            self.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))
        self.settings = self._check({n: self.get_parameter(n).value for n in DEFAULTS})
        self.add_on_set_parameters_callback(self._on_set_parameters)
        gaitmod.nominal_gait()     # solve the nominal gait now: the first cold request is faster
        self.requests = 0
        self.srv = self.create_service(FindGait, "~/find_gait", self._handle)
        self.get_logger().info(f"serving {self.resolve_service_name('~/find_gait')}")

    @staticmethod
    def _check(v: dict[str, Any]) -> dict[str, Any]:
        cap, mt, tl = v["max_iterations_cap"], v["min_tolerance"], v["time_limit_s"]
        if isinstance(cap, bool) or not isinstance(cap, int) or not 1 <= cap <= 10000:
            raise ParameterError(f"max_iterations_cap must be an integer in [1, 10000], got {cap!r}")
        for name, val, lo, hi in (("min_tolerance", mt, 1e-16, MAX_TOLERANCE), ("time_limit_s", tl, 0.01, 86400.0)):
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not (lo <= float(val) <= hi):
                raise ParameterError(f"{name} must be a number in [{lo:g}, {hi:g}], got {val!r}")
        return {"max_iterations_cap": int(cap), "min_tolerance": float(mt), "time_limit_s": float(tl)}

    def _on_set_parameters(self, params) -> SetParametersResult:
        v = dict(self.settings)
        for p in params:
            if p.name not in DEFAULTS:
                return SetParametersResult(successful=False, reason=f"unknown parameter {p.name}")
            v[p.name] = p.value
        try:
            self.settings = self._check(v)
        except ParameterError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _handle(self, request: FindGait.Request, response: FindGait.Response) -> FindGait.Response:
        self.requests += 1
        t0 = time.monotonic()
        try:
            # a shutdown (SIGTERM shuts the context down; the search would run on for up to
            # time_limit_s) stops the search between Newton iterations
            d = solve_request(request, should_stop=lambda: not self.context.ok(), **self.settings)
        except Exception as e:  # noqa: BLE001 - every request gets an answer
            self.get_logger().error(f"request {self.requests}: internal error: {type(e).__name__}: {e}")
            d = rejected_dict(request.foot, request.params, Status.INTERNAL_ERROR,
                              f"internal error: {type(e).__name__}: {e}")
        try:
            fill_result(response.result, d)
        except Exception as e:  # noqa: BLE001 - e.g. a value the message cannot hold
            response.result = GaitResult()
            fill_result(response.result, rejected_dict({"ra": math.nan, "rb": math.nan}, None, Status.INTERNAL_ERROR,
                                                       f"internal error building the result: {type(e).__name__}: {e}"))
        self.get_logger().debug(f"request {self.requests}: status {d['status']} in {time.monotonic() - t0:.3f} s")
        return response


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rollover-gait-server", description="FindGait service over the core.")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--index", type=int, default=0, help="serve /rollover/gait_<INDEX>/find_gait (0)")
    g.add_argument("--name", default=None, help="node name instead of gait_<INDEX>")
    return p


def node_name(args: argparse.Namespace) -> str:
    if args.name:
        return args.name
    if args.index < 0:
        raise _node.ConfigError(f"--index must be >= 0, got {args.index}")
    return f"gait_{args.index}"


def main(argv: list[str] | None = None) -> int:
    return _node.run("rollover-gait-server", lambda a: GaitServer(node_name(a)), build_parser(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
