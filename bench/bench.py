"""Issue 5's benchmark: the plain scipy baseline (bench/baseline.py) against the core, side by side.

Run through bench/run. Prints ONE table (case | baseline | ours | ratio) with the core count
and the date, then the agreement check the comparison rests on and notes.

    bench/run [--quick] [--markdown] [--no-baseline] [--workers N]

Protocol
* step map: P at the nominal fixed point; median of repeats (baseline 3, ours 50).
* find_gait, cold: each repeat of ours runs in a fresh interpreter (no gait caches, no atlas of
  solved gaits); time from the call, after the imports. The baseline starts from the same
  NOMINAL_GUESS_B; for ra = 0.2 both solve the nominal gait first and continue from it (the core
  by its own find_gait, the baseline by bench/baseline.continue_to with the same 0.02 m steps).
* sweeps: rollover.sweep.run_sweep in a fresh process, `--workers` worker processes; peak memory
  is the peak of the summed RSS of the sweep's whole process tree, sampled every 0.1 s.
* simulator node: rollover_ros.sim_node, when it exists.
"""
from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
import math
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import threading
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
PY = str(ROOT / ".venv" / "bin" / "python")
sys.path.insert(0, str(HERE))


# --------------------------------------------------------------------------------------------
# jobs run in a fresh interpreter:  python bench/bench.py --job NAME ARGS...
def job_find_gait(ra: float, rb: float) -> dict:
    from rollover.gait import find_gait
    from rollover.params import NOMINAL
    p = NOMINAL.replace(ra=ra, rb=rb)
    t0 = time.perf_counter()
    g = find_gait(p)
    dt = time.perf_counter() - t0
    return {"time": dt, "found": g.found, "iterations": g.iterations, "residual": g.residual,
            "x": [float(v) for v in g.fixed_point],
            "eig": [[float(z.real), float(z.imag)] for z in g.eigenvalues]}


def job_sweep(n: int, slopes_deg: list[float], workers: int) -> dict:
    import numpy as np
    from rollover import sweep
    ra = np.linspace(0.01, 0.40, n)
    t0 = time.perf_counter()
    res = sweep.run_sweep(ra, ra, [math.radians(s) for s in slopes_deg], workers=workers)
    dt = time.perf_counter() - t0
    gaits = list(res.values()) if isinstance(res, dict) else list(res)
    import resource
    return {"time": dt, "points": len(gaits), "found": sum(bool(g.found) for g in gaits),
            "stable": sum(bool(g.stable) for g in gaits),
            "maxrss_self_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "maxrss_children_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}


def run_job(*args: str, sample_memory: bool = False) -> dict:
    """Run a job in a fresh interpreter; its JSON result (+ 'peak_tree_mb' if sampled)."""
    proc = subprocess.Popen([PY, str(HERE / "bench.py"), "--job", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=str(ROOT))
    peak = [0.0]
    if sample_memory:
        def sampler():
            while proc.poll() is None:
                peak[0] = max(peak[0], tree_rss_mb(proc.pid))
                time.sleep(0.1)
        th = threading.Thread(target=sampler, daemon=True)
        th.start()
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"job {args} failed ({proc.returncode}):\n{err[-3000:]}")
    r = json.loads(out.strip().splitlines()[-1])
    if sample_memory:
        th.join()
        r["peak_tree_mb"] = peak[0]
    return r


def tree_rss_mb(pid: int) -> float:
    """Summed VmRSS of pid and all its descendants, MB (Linux /proc)."""
    children: dict[int, list[int]] = {}
    for d in pathlib.Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d.name))
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        todo.extend(children.get(p, []))
        try:
            for line in pathlib.Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += float(line.split()[1]) / 1024
        except OSError:
            pass
    return total


# --------------------------------------------------------------------------------------------
def median_time(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def fmt_t(t: float | None) -> str:
    if t is None or not math.isfinite(t):
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.0f} us"
    if t < 1:
        return f"{t * 1e3:.1f} ms"
    return f"{t:.2f} s"


def eig_diff(a, b) -> float:
    """Largest difference of the sorted moduli (|eig|) of two spectra."""
    import numpy as np
    a, b = np.sort(np.abs(np.asarray(a))), np.sort(np.abs(np.asarray(b)))
    return float(np.max(np.abs(a - b)))


def to_complex(e) -> "np.ndarray":
    import numpy as np
    return np.array([complex(r, i) for r, i in e])


def agreement(name, B, p, r, xc, ec, maps, where="") -> str:
    """The check every time comparison rests on: same fixed point (1e-6), same |eigenvalues| (1e-4).

    The timed baseline reports forward-difference eigenvalues (h = 1e-6, the plain way); at
    rtol 1e-8 they are noisy for pointy feet (1e-3), so the agreement is judged on a
    central-difference Jacobian (h = 1e-5, 16 more step maps, untimed) at the baseline's own
    fixed point."""
    import numpy as np
    if not r.converged:
        return f"agreement, {name}: the baseline did not converge ({r.message}): DISAGREE"
    dx = float(np.max(np.abs(r.fixed_point - xc)))
    Jc = B.jacobian_central(p, r.fixed_point)
    de_c = eig_diff(np.linalg.eigvals(Jc), ec)
    de_f = eig_diff(r.eigenvalues, ec)
    ok = dx < 1e-6 and de_c < 1e-4
    return (f"agreement, {name}: baseline residual {r.residual:.1e} ({r.iterations} iterations, {maps} step maps{where}); "
            f"max|x*_baseline - x*_core| = {dx:.1e} (need < 1e-6); max||eig_b| - |eig_core|| = {de_c:.1e} "
            f"with the baseline's central differences (need < 1e-4; its forward differences: {de_f:.1e}): "
            + ("OK" if ok else "DISAGREE" + (" (the core's forward-difference truncation, bench/README.md)" if dx < 1e-6 else "")))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, a 10x10 sweep")
    ap.add_argument("--markdown", action="store_true", help="print the table as markdown")
    ap.add_argument("--no-baseline", action="store_true", help="skip the (slow) baseline columns")
    ap.add_argument("--workers", type=int, default=2, help="sweep worker processes (default 2)")
    ap.add_argument("--job", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.job:
        name, args = a.job[0], a.job[1:]
        if name == "find_gait":
            r = job_find_gait(float(args[0]), float(args[1]))
        elif name == "sweep":
            r = job_sweep(int(args[0]), [float(s) for s in args[1].removeprefix("deg=").split(",")], int(args[2]))
        else:
            raise SystemExit(f"unknown job {name}")
        print(json.dumps(r))
        return 0

    import numpy as np
    import baseline as B
    from rollover import step as corestep
    from rollover.params import NOMINAL

    quick = a.quick
    rows: list[tuple[str, str, str, str]] = []
    notes: list[str] = []
    log = lambda msg: print(msg, file=sys.stderr, flush=True)   # progress on stderr, the table on stdout

    def row(case, tb, to, unit_fmt=fmt_t):
        ratio = f"{tb / to:.0f}x" if (tb is not None and to and math.isfinite(tb) and math.isfinite(to)) else "-"
        rows.append((case, unit_fmt(tb), unit_fmt(to), ratio))

    # ---- find_gait, nominal, cold -------------------------------------------------------------
    n_cold = 3 if quick else 5
    log(f"find_gait nominal, ours: {n_cold} fresh processes ...")
    ours_nom = [run_job("find_gait", str(NOMINAL.ra), str(NOMINAL.rb)) for _ in range(n_cold)]
    t_ours_nom = statistics.median(r["time"] for r in ours_nom)
    xc = np.array(ours_nom[0]["x"])
    ec = to_complex(ours_nom[0]["eig"])

    # ---- one step map -------------------------------------------------------------------------
    log("step map ...")
    t_ours_map = median_time(lambda: corestep.step_map(NOMINAL, xc), 20 if quick else 50)
    t_base_map = None
    if not a.no_baseline:
        B.COUNT.rhs = 0
        t_base_map = median_time(lambda: B.step_map(NOMINAL, xc), 1 if quick else 3)
        rhs_per_map = B.COUNT.rhs / (1 if quick else 3)
    row("step map P(x*), nominal", t_base_map, t_ours_map)

    # ---- baseline find_gait nominal (cold guess) ---------------------------------------------
    t_base_nom = None
    if not a.no_baseline:
        log("find_gait nominal, baseline (about a minute) ...")
        B.COUNT.steps = 0
        t0 = time.perf_counter()
        rb_nom = B.find_gait(NOMINAL)
        t_base_nom = time.perf_counter() - t0
        maps_nom = B.COUNT.steps
        notes.append(agreement("nominal", B, NOMINAL, rb_nom, xc, ec, maps_nom))
    row("find_gait nominal, cold", t_base_nom, t_ours_nom)

    # ---- find_gait ra = 0.2 -------------------------------------------------------------------
    ra2, rb2 = 0.2, 0.363
    log(f"find_gait ra={ra2} rb={rb2}, ours ...")
    ours_2 = [run_job("find_gait", str(ra2), str(rb2)) for _ in range(n_cold)]
    t_ours_2 = statistics.median(r["time"] for r in ours_2)
    t_base_2 = None
    if quick and not a.no_baseline:
        notes.append(f"--quick: the baseline's find_gait ra={ra2} (continuation, ~270 step maps, ~5 min) runs in the full run only")
    if not a.no_baseline and not quick and rb_nom.converged:
        log(f"find_gait ra={ra2}, baseline: continuation from its nominal gait (several minutes) ...")
        p2 = NOMINAL.replace(ra=ra2, rb=rb2)
        B.COUNT.steps = 0
        t0 = time.perf_counter()
        r2 = B.continue_to(p2, NOMINAL, rb_nom.fixed_point)
        t_base_2 = time.perf_counter() - t0 + t_base_nom      # cold: the nominal solve is part of it
        notes.append(agreement(f"ra={ra2} rb={rb2}", B, p2, r2, np.array(ours_2[0]["x"]),
                               to_complex(ours_2[0]["eig"]), B.COUNT.steps, " after the nominal gait"))
    row(f"find_gait ra={ra2} rb={rb2}, cold", t_base_2, t_ours_2)

    # ---- sweeps -------------------------------------------------------------------------------
    have_sweep = importlib.util.find_spec("rollover.sweep") is not None
    n = 10 if quick else 40
    peaks = []
    if have_sweep:
        log(f"sweep {n}x{n} on -2 deg, {a.workers} workers ...")
        s1 = run_job("sweep", str(n), "deg=-2", str(a.workers), sample_memory=True)
        rows.append((f"sweep {n}x{n}, -2 deg ({s1['found']}/{s1['points']} found, {s1['stable']} stable)", "-",
                     fmt_t(s1["time"]), "-"))
        peaks.append(s1["peak_tree_mb"])
        log(f"sweep {n}x{n}x3 (Fig. 7) ...")
        s3 = run_job("sweep", str(n), "deg=-1.7,-2,-2.2", str(a.workers), sample_memory=True)
        rows.append((f"sweep {n}x{n}x3 slopes -1.7/-2/-2.2 ({s3['found']}/{s3['points']} found)", "-",
                     fmt_t(s3["time"]), "-"))
        peaks.append(s3["peak_tree_mb"])
        rows.append(("peak memory of a sweep (RSS, whole process tree)", "-", f"{max(peaks):.0f} MB", "-"))
        notes.append(f"sweep memory: summed RSS of the process tree {', '.join(f'{p:.0f}' for p in peaks)} MB; "
                     f"ru_maxrss self {s3['maxrss_self_mb']:.0f} MB, largest worker {s3['maxrss_children_mb']:.0f} MB")
        if quick:
            notes.append("--quick: the sweeps are 10x10; the issue's targets are for 40x40 (1600) and 40x40x3 (4800)")
    else:
        rows.append(("sweep 40x40, -2 deg", "-", "-", "-"))
        rows.append(("sweep 40x40x3 slopes", "-", "-", "-"))
        notes.append("sweeps: rollover.sweep does not exist yet")

    # ---- simulator node -----------------------------------------------------------------------
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    have_sim = False
    try:
        have_sim = importlib.util.find_spec("rollover_ros.sim_node") is not None
    except (ImportError, ValueError):
        pass
    if have_sim:
        steps = 5 if quick else 10
        for mr, label in ((30.0, "data + /clock at 1 kHz, markers 30 Hz"), (1000.0, "every topic at 1 kHz, markers too")):
            log(f"sim node, {label}, {steps} steps ...")
            try:
                out = subprocess.run([PY, str(HERE / "sim_throughput.py"), "--steps", str(steps), "--marker-rate", str(mr),
                                      "--json"], capture_output=True, text=True, cwd=str(ROOT), timeout=600)
                r = json.loads(out.stdout.strip().splitlines()[-1])
            except (subprocess.TimeoutExpired, json.JSONDecodeError, IndexError) as e:
                r = {"ok": False, "error": repr(e)}
            if r.get("ok"):
                rows.append((f"sim node, {label} (sim s / wall s)", "-", f"{r['throughput']:.1f}x", "-"))
                js = r["topics"]["walker/joint_states"]
                clk = r["topics"]["/clock"]
                notes.append(f"sim node ({label}): {r['sim_s']:.2f} s simulated in {r['wall_s']:.2f} s wall, "
                             f"{r['messages']} messages received by a subscriber in another process, "
                             f"{'every data sample' if r['complete'] else 'NOT every data sample'} "
                             f"({js['received']} per data topic); /clock {clk['received']}"
                             + (f", {clk['gaps']} tick(s) skipped at {clk.get('gap_at')}" if clk.get("gaps") else "")
                             + f"; markers {r['topics']['walker/markers']['received']}"
                             + (f" ({r['topics']['walker/markers']['gaps']} gaps)" if r['topics']['walker/markers'].get('gaps') else "")
                             + f"; CPU node {r['node_cpu_s']:.1f} s (incl. start-up), subscriber {r['subscriber_cpu_s']:.1f} s")
            else:
                rows.append((f"sim node, {label}", "-", "failed", "-"))
                notes.append(f"sim node ({label}): {r.get('error', '')[:300]}")
    else:
        rows.append(("sim node throughput (sim s / wall s)", "-", "-", "-"))
        notes.append("sim node: skipped, rollover_ros.sim_node does not exist yet")

    if not a.no_baseline:
        notes.append(f"baseline: scipy solve_ivp {B.INTEGRATOR}, rtol {B.RTOL:g}, atol {B.ATOL:g}, numpy RHS from "
                     f"rollover.model_gen ({rhs_per_map:.0f} RHS evaluations per step map incl. events), "
                     f"forward-difference Jacobian h = {B.FD_STEP:g}, full Newton (8 + 1 step maps per iteration)")
    notes.append(f"ours: {n_cold} cold runs, each in a fresh interpreter: nominal "
                 + ", ".join(fmt_t(r['time']) for r in ours_nom) + f"; ra={ra2} " + ", ".join(fmt_t(r['time']) for r in ours_2))

    # ---- print ----------------------------------------------------------------------------------
    head = ("case", "baseline", "ours", "ratio")
    nproc = os.cpu_count()
    try:
        nproc = int(subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip())
    except (OSError, ValueError):
        pass
    stamp = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    title = f"rollover bench{' --quick' if quick else ''}: {stamp}, nproc {nproc}, {platform.processor() or platform.machine()}, load average {load}"
    if a.markdown:
        print(f"**{title}**\n")
        print("| " + " | ".join(head) + " |")
        print("|" + "|".join(["---"] + ["---:"] * 3) + "|")
        for r in rows:
            print("| " + " | ".join(r) + " |")
        print()
        for s in notes:
            print(f"- {s}")
    else:
        w = [max(len(r[i]) for r in rows + [head]) for i in range(4)]
        print(title)
        print("  ".join(h.ljust(w[0]) if i == 0 else h.rjust(w[i]) for i, h in enumerate(head)))
        print("  ".join("-" * x for x in w))
        for r in rows:
            print("  ".join(c.ljust(w[0]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(r)))
        print()
        for s in notes:
            print(f"* {s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
