"""Foot-shape sweeps: the (ra, rb, slope) grid, its warm-start order, and a parallel runner.

A sweep is a graph: grid points are nodes, grid neighbours are edges. The `Scheduler` hands out
a point once a neighbour of it is solved, with that neighbour's fixed point as the warm start
(continuation from it, paper sec. III.A's "gradually increased"), so every query starts one grid
spacing from a known gait. Points whose every neighbour failed are tried from the nearest solved
gait anywhere, last. The in-process runner (`run_sweep`) spreads the scheduler over worker
processes; the ROS sweep manager spreads the same scheduler over gait services. Lengths m, slopes rad.
"""
from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Callable, Iterable, Sequence

import numpy as np

from .errors import ParameterError, Status
from .gait import Gait, continuation_steps, find_gait
from .params import NOMINAL, Params

Key = tuple[float, float, float]


def key_of(ra: float, rb: float, slope: float) -> Key:
    """A grid point's identity (same rounding as rollover.bags.gait_key)."""
    return (round(float(ra), 12), round(float(rb), 12), round(float(slope), 12))


def parse_range(text: str) -> np.ndarray:
    """'start:stop:N' (N points, ends included), 'a,b,c' or a single number -> values."""
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or n > 10000:
                raise ParameterError(f"grid '{text}': the count must be between 1 and 10000")
            vals = np.linspace(a, b, n)
        else:
            vals = np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        raise ParameterError(f"grid '{text}' is not start:stop:N or a comma-separated list of numbers") from None
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ParameterError(f"grid '{text}' must hold finite numbers")
    return vals


@dataclasses.dataclass(frozen=True)
class Task:
    key: Key
    params: Params
    index: tuple[int, int, int]        # (i_ra, i_rb, i_slope) in the grid


def plan(ra_values: Sequence[float], rb_values: Sequence[float], slopes: Sequence[float],
         base: Params = NOMINAL) -> list[Task]:
    """Every grid point as a Task; Params are validated here (a bad grid fails before any work)."""
    tasks = []
    for k, a in enumerate(slopes):
        for i, ra in enumerate(ra_values):
            for j, rb in enumerate(rb_values):
                p = base.replace(ra=float(ra), rb=float(rb), slope=float(a))
                tasks.append(Task(key_of(ra, rb, a), p, (i, j, k)))
    if len({t.key for t in tasks}) != len(tasks):
        raise ParameterError("the grid has repeated points")
    return tasks


class Scheduler:
    """Which grid point to solve next, and from which solved gait.

    `next()` returns (task, start) with start = (params, fixed point, Jacobian) of a solved neighbour, or
    None for a cold start; it returns None when nothing is ready (wait for a `complete`)."""

    def __init__(self, tasks: Iterable[Task], base: Params = NOMINAL, done: dict[Key, Gait] | None = None):
        self.tasks = {t.key: t for t in tasks}
        self.by_index = {t.index: t.key for t in self.tasks.values()}
        self.pending = set(self.tasks)
        self.running: set[Key] = set()
        self.solved: dict[Key, tuple[Params, np.ndarray, np.ndarray | None]] = {}
        self.results: dict[Key, Gait] = {}
        self.base = base
        self.ready: dict[Key, Key] = {}   # pending key -> the solved neighbour to start from
        for key, g in (done or {}).items():
            if key in self.tasks:
                self.pending.discard(key)
                self.results[key] = g
                if g.found:
                    self.solved[key] = (g.params, g.fixed_point, g.jacobian)
        for key in list(self.solved):
            self._release(key)
        self.seeded = bool(self.solved)

    def neighbours(self, key: Key) -> list[Key]:
        i, j, k = self.tasks[key].index
        out = []
        for d in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
            n = self.by_index.get((i + d[0], j + d[1], k + d[2]))
            if n is not None:
                out.append(n)
        return out

    def _release(self, key: Key) -> None:
        for n in self.neighbours(key):
            if n in self.pending and n not in self.ready:
                self.ready[n] = key

    @property
    def finished(self) -> bool:
        return not self.pending and not self.running

    def next(self) -> tuple[Task, tuple[Params, np.ndarray, np.ndarray | None] | None] | None:
        if not self.pending:
            return None
        if not self.seeded:
            # the point nearest the nominal gait starts the sweep, by continuation from it
            key = min(self.pending, key=lambda k: continuation_steps(self.base, self.tasks[k].params))
            self.seeded = True
            return self._take(key, None)
        if self.ready:
            # breadth first: the oldest released point
            key = next(iter(self.ready))
            return self._take(key, self.solved[self.ready[key]])
        if self.running:
            return None
        # every remaining point has no solved neighbour: start from the nearest solved gait
        key = next(iter(sorted(self.pending)))
        p = self.tasks[key].params
        if self.solved:
            src = min(self.solved.values(), key=lambda s: continuation_steps(s[0], p))
            return self._take(key, src)
        return self._take(key, None)

    def _take(self, key: Key, start: tuple[Params, np.ndarray, np.ndarray | None] | None):
        self.pending.discard(key)
        self.ready.pop(key, None)
        self.running.add(key)
        return self.tasks[key], start

    def complete(self, key: Key, gait: Gait) -> None:
        self.running.discard(key)
        self.results[key] = gait
        if gait.found:
            self.solved[key] = (gait.params, gait.fixed_point, gait.jacobian)
            self._release(key)

    def requeue(self, key: Key) -> None:
        """A query was lost (its worker died): hand it out again."""
        self.running.discard(key)
        self.pending.add(key)
        if not self.solved:
            self.seeded = False          # the seed itself was lost: start over from it
        for n in self.neighbours(key):
            if n in self.solved:
                self.ready[key] = n
                break


def solve_task(params: Params, start: tuple[Params, np.ndarray, np.ndarray | None] | None) -> Gait:
    """One grid point: continuation from a solved neighbour (its fixed point and Jacobian), else
    the cold start of find_gait."""
    if start is None:
        return find_gait(params)
    return find_gait(params, guess=start[1], guess_params=start[0], guess_jacobian=start[2])


def _worker_init() -> None:
    # one worker per core already: the Jacobian's step maps run on the worker's own thread
    os.environ["ROLLOVER_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def run_sweep(ra_values: Sequence[float], rb_values: Sequence[float], slopes: Sequence[float],
              base: Params = NOMINAL, workers: int | None = None,
              on_result: Callable[[Task, Gait], None] | None = None,
              progress: Callable[[int, int], None] | None = None,
              done: dict[Key, Gait] | None = None,
              should_stop: Callable[[], bool] | None = None) -> dict[Key, Gait]:
    """Solve every grid point; results by key. `on_result` sees each as it arrives (bag writing),
    `done` holds results already known (resume), `should_stop()` cancels (returns what is done)."""
    tasks = plan(ra_values, rb_values, slopes, base)
    sched = Scheduler(tasks, base, done)
    total = len(tasks)
    n_done = total - len(sched.pending)
    if progress:
        progress(n_done, total)
    workers = workers or max(1, len(os.sched_getaffinity(0)))
    if workers == 1:
        while not sched.finished and not (should_stop and should_stop()):
            item = sched.next()
            assert item is not None
            task, start = item
            g = solve_task(task.params, start)
            sched.complete(task.key, g)
            n_done += 1
            if on_result:
                on_result(task, g)
            if progress:
                progress(n_done, total)
        return sched.results
    # forkserver, not fork: the caller may hold threads or rclpy objects (a ROS node, a test
    # process) that a forked child must not inherit; the fork server is a fresh interpreter.
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["rollover.sweep"])
    with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, mp_context=ctx) as pool:
        futures: dict[Future, Task] = {}
        while not sched.finished:
            stop = bool(should_stop and should_stop())
            while not stop and len(futures) < 2 * workers:
                item = sched.next()
                if item is None:
                    break
                task, start = item
                futures[pool.submit(solve_task, task.params, start)] = task
            if not futures:
                break
            finished, _ = wait(futures, return_when=FIRST_COMPLETED)
            for f in finished:
                task = futures.pop(f)
                try:
                    g = f.result()
                except Exception as e:      # a worker crash must not lose the sweep
                    from .gait import failed
                    g = failed(task.params, Status.INTERNAL_ERROR, f"worker failed: {e!r}")
                sched.complete(task.key, g)
                n_done += 1
                if on_result:
                    on_result(task, g)
                if progress:
                    progress(n_done, total)
    return sched.results


def sweep_info(ra_values: Sequence[float], rb_values: Sequence[float], slopes: Sequence[float],
               base: Params) -> str:
    """JSON header of a sweep bag: the grid and the biped parameters."""
    return json.dumps({
        "ra_values_m": [float(v) for v in ra_values], "rb_values_m": [float(v) for v in rb_values],
        "slopes_rad": [float(v) for v in slopes], "slopes_deg": [math.degrees(v) for v in slopes],
        "params": {k: v for k, v in base.as_dict().items() if k not in ("ra", "rb", "slope")},
        "created_unix_s": time.time(),
    })
