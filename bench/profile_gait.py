"""Where the core's find_gait spends its time (issue 5: pick levers by profile, not by guess).

    .venv/bin/python bench/profile_gait.py [--ra 0.2 --rb 0.363] [--threads N] [--top 15]

Runs find_gait cold (the gait module's caches cleared) under counting wrappers of the native
calls, then once more under cProfile, and prints: wall time; time inside the compiled step map
(native.step / native.step_many) vs the Python around it; step maps per phase of the search
(Newton residuals, Jacobian columns, backtracking, describe()); RHS evaluations and accepted
integrator steps per step map (from the core's own counters, OUT_NRHS and OUT_NSTEPS).
"""
from __future__ import annotations

import argparse
import cProfile
import collections
import io
import os
import pstats
import sys
import time
import traceback


def clear_caches(gait) -> None:
    for name in dir(gait):
        obj = getattr(gait, name)
        if name.startswith("_") and name.lstrip("_").isupper() and isinstance(obj, (dict, list, set)):
            obj.clear()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ra", type=float, default=None)
    ap.add_argument("--rb", type=float, default=None)
    ap.add_argument("--threads", type=int, default=None, help="ROLLOVER_THREADS for step_many")
    ap.add_argument("--top", type=int, default=15)
    a = ap.parse_args(argv)
    if a.threads is not None:
        os.environ["ROLLOVER_THREADS"] = str(a.threads)

    import numpy as np
    from rollover import gait, native
    from rollover.params import NOMINAL

    p = NOMINAL
    if a.ra is not None or a.rb is not None:
        p = NOMINAL.replace(ra=a.ra if a.ra is not None else NOMINAL.ra, rb=a.rb if a.rb is not None else NOMINAL.rb)

    # ---- counting wrappers -------------------------------------------------------------------
    orig_step, orig_many = native.step, native.step_many
    stats = collections.Counter()
    native_time = [0.0]
    per_map = []          # (n_rhs, n_accepted) per step map

    def caller() -> str:
        names = [f.name for f in traceback.extract_stack(limit=12)]
        for n in reversed(names[:-2]):
            if n in ("describe", "jacobian"):
                return n
            if n == "newton":
                return "newton"
        return names[-3]

    def step(P, opt, x, sample_cap=0):
        t0 = time.perf_counter()
        out, s = orig_step(P, opt, x, sample_cap)
        native_time[0] += time.perf_counter() - t0
        stats["step maps: " + caller() + " (native.step)"] += 1
        per_map.append((out[native.OUT_NRHS], out[native.OUT_NSTEPS]))
        return out, s

    def step_many(P, opt, X, nthreads=None):
        t0 = time.perf_counter()
        r = orig_many(P, opt, X, nthreads)
        native_time[0] += time.perf_counter() - t0
        stats["step maps: " + caller() + " (native.step_many)"] += len(X)
        return r

    def run() -> "gait.Gait":
        clear_caches(gait)
        return gait.find_gait(p)

    native.step, native.step_many = step, step_many
    try:
        t0 = time.perf_counter()
        g = run()
        wall = time.perf_counter() - t0
    finally:
        native.step, native.step_many = orig_step, orig_many

    # cost of a step map from the core's own counters (the same states as the Jacobian columns)
    x = g.fixed_point
    out, _ = orig_step(p.vector(), native.options(), x)
    reps = 50
    t0 = time.perf_counter()
    for _ in range(reps):
        orig_step(p.vector(), native.options(), x)
    t_map = (time.perf_counter() - t0) / reps
    X = np.repeat(x[None, :], 8, axis=0) + 1e-6 * np.eye(8)
    t_many = {}
    for nt in (1, 2):
        t0 = time.perf_counter()
        for _ in range(10):
            orig_many(p.vector(), native.options(), X, nt)
        t_many[nt] = (time.perf_counter() - t0) / 10

    n_maps = sum(stats.values())
    print(f"find_gait(ra={p.ra}, rb={p.rb}) cold: {wall * 1e3:.1f} ms wall, found={g.found}, "
          f"{g.iterations} Newton iterations, residual {g.residual:.2e}, ROLLOVER_THREADS={native.threads()}")
    print(f"  inside native calls: {native_time[0] * 1e3:.1f} ms ({native_time[0] / wall:.0%}); "
          f"Python around them: {(wall - native_time[0]) * 1e3:.1f} ms ({1 - native_time[0] / wall:.0%})")
    print(f"  step maps: {n_maps} in all")
    for k, v in sorted(stats.items()):
        print(f"    {v:4d}  {k}")
    print(f"  one step map at x*: {t_map * 1e3:.2f} ms, {int(out[native.OUT_NRHS])} RHS evaluations, "
          f"{int(out[native.OUT_NSTEPS])} accepted DOP853 steps "
          f"({out[native.OUT_NRHS] / max(out[native.OUT_NSTEPS], 1):.1f} RHS per accepted step); "
          f"t_HS {out[native.OUT_T_HS]:.3f} s, t_TO {out[native.OUT_T_TO]:.3f} s")
    print(f"  8 Jacobian columns in step_many: {t_many[1] * 1e3:.1f} ms on 1 thread, {t_many[2] * 1e3:.1f} ms on 2")
    print(f"  RHS cost: {t_map / out[native.OUT_NRHS] * 1e9:.0f} ns per evaluation (incl. the integrator)")
    if per_map:
        nr = np.array(per_map)
        print(f"  native.step calls during the search: mean {nr[:, 0].mean():.0f} RHS, {nr[:, 1].mean():.0f} accepted steps")

    pr = cProfile.Profile()
    pr.enable()
    run()
    pr.disable()
    s = io.StringIO()
    pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(a.top)
    print("\ncProfile (tottime), a second cold run:")
    print("\n".join(s.getvalue().splitlines()[4:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
