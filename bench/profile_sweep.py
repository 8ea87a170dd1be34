"""Per-point cost of a sweep (issue 5: which lever for 40 x 40 in 2 minutes).

    .venv/bin/python bench/profile_sweep.py [--ra 0.01:0.40:40] [--rb 0.20:0.29:10] [--slopes -2]

Runs rollover.sweep.run_sweep on one worker (in this process) with counting wrappers around the
native step maps and around sweep.solve_task, and prints the cost per grid point: wall time,
step maps, Newton iterations, split by found / not found, and the share of the time in the
Jacobians, the Newton residuals and describe(). Lengths m, slopes deg.
"""
from __future__ import annotations

import argparse
import collections
import math
import sys
import time
import traceback


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ra", default="0.01:0.40:40")
    ap.add_argument("--rb", default="0.20:0.29:10")
    ap.add_argument("--slopes", default="-2", help="comma-separated, degrees")
    a = ap.parse_args(argv)

    import numpy as np
    from rollover import native, sweep

    ra, rb = sweep.parse_range(a.ra), sweep.parse_range(a.rb)
    slopes = [math.radians(float(s)) for s in a.slopes.split(",")]
    orig_step, orig_many, orig_task = native.step, native.step_many, sweep.solve_task
    cur = collections.Counter()
    tcur = collections.Counter()

    def where() -> str:
        for f in reversed(traceback.extract_stack(limit=14)[:-2]):
            if f.name in ("describe", "jacobian", "newton"):
                return f.name
        return "other"

    def step(P, opt, x, sample_cap=0):
        t0 = time.perf_counter()
        r = orig_step(P, opt, x, sample_cap)
        k = where()
        cur[k] += 1
        tcur[k] += time.perf_counter() - t0
        return r

    def step_many(P, opt, X, nthreads=None):
        t0 = time.perf_counter()
        r = orig_many(P, opt, X, nthreads)
        cur["jacobian"] += len(X)
        tcur["jacobian"] += time.perf_counter() - t0
        return r

    rec = []

    def task(params, start):
        cur.clear()
        tcur.clear()
        t0 = time.perf_counter()
        g = orig_task(params, start)
        rec.append((time.perf_counter() - t0, sum(cur.values()), g.iterations, g.found, start is None,
                    dict(cur), dict(tcur), g.status.name))
        return g

    native.step, native.step_many, sweep.solve_task = step, step_many, task
    t0 = time.perf_counter()
    res = sweep.run_sweep(ra, rb, slopes, workers=1)
    wall = time.perf_counter() - t0
    native.step, native.step_many, sweep.solve_task = orig_step, orig_many, orig_task

    t = np.array([r[0] for r in rec])
    maps = np.array([r[1] for r in rec])
    found = np.array([r[3] for r in rec])
    print(f"{len(rec)} points ({len(ra)} ra x {len(rb)} rb x {len(slopes)} slopes) on 1 worker: {wall:.1f} s, "
          f"{found.sum()} found")
    for name, m in (("found", found), ("not found", ~found)):
        if m.any():
            print(f"  {name:9s}: {m.sum():5d} points, {t[m].mean() * 1e3:7.1f} ms mean, {np.median(t[m]) * 1e3:7.1f} ms median, "
                  f"{t[m].max() * 1e3:7.1f} ms max, {maps[m].mean():5.1f} step maps mean, "
                  f"{np.mean([r[2] for r, k in zip(rec, m) if k]):.1f} Newton iterations mean; {t[m].sum():.1f} s in all")
    tot = collections.Counter()
    tt = collections.Counter()
    for r in rec:
        tot.update(r[5])
        tt.update(r[6])
    print("  step maps by caller: " + ", ".join(f"{k} {v} ({tt[k]:.1f} s)" for k, v in tot.most_common()))
    print(f"  time outside the step maps: {t.sum() - sum(tt.values()):.1f} s of {t.sum():.1f} s")
    slow = sorted(rec, key=lambda r: -r[0])[:5]
    print("  slowest points: " + "; ".join(f"{r[0] * 1e3:.0f} ms, {r[1]} maps, {r[7]}" for r in slow))
    print(f"  per point for 1600 on 2 workers at this rate: {t.mean() * 1600 / 2:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
