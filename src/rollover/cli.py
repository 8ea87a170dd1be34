"""The `rollover` command line: gait, simulate, sweep, analyze, animate, bag.

Degrees appear here only (slopes); everything below is SI/rad. Bad input exits 2 with one line on
stderr; a gait that does not exist is a result (exit 0), not an error.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Sequence

import numpy as np

from .errors import ParameterError
from .params import NOMINAL, Params


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:   # one line, not argparse's usage block
        raise UsageError(message)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _add_biped(p: argparse.ArgumentParser, slopes: bool = False) -> None:
    p.add_argument("--ra", type=_number, default=NOMINAL.ra, help="foot semi-axis across the leg, m (0.363)")
    p.add_argument("--rb", type=_number, default=NOMINAL.rb, help="foot semi-axis along the leg, m (0.363)")
    if not slopes:
        p.add_argument("--slope-deg", type=_number, default=-2.0, help="floor slope, degrees, negative = downhill (-2)")
    p.add_argument("--M", type=_number, default=NOMINAL.M, help="hip mass, kg (80)")
    p.add_argument("--m", type=_number, default=NOMINAL.m, help="foot mass, kg (1.296)")
    p.add_argument("--l", type=_number, default=NOMINAL.l, help="foot mass height above the foot bottom, m (0.1485)")
    p.add_argument("--k", type=_number, default=NOMINAL.k, help="leg stiffness, N/m (23309)")
    p.add_argument("--b", type=_number, default=NOMINAL.b, help="leg damping, N s/m (909.56)")
    p.add_argument("--lnat", type=_number, default=NOMINAL.Lnat, help="natural leg length, m (1)")
    p.add_argument("--leg-ref", choices=("A", "B"), default="B",
                   help="leg length measured from the foot bottom (B, default) or the ellipse centre (A)")


def _params(a: argparse.Namespace, slope_deg: float | None = None) -> Params:
    deg = a.slope_deg if slope_deg is None else slope_deg
    if not math.isfinite(deg):
        raise ParameterError(f"slope must be finite, got {deg}")
    return Params(M=a.M, m=a.m, l=a.l, k=a.k, b=a.b, Lnat=a.lnat, ra=a.ra, rb=a.rb,
                  slope=math.radians(deg), leg_ref=a.leg_ref)


def _guess(text: str | None) -> np.ndarray | None:
    if text is None:
        return None
    vals = [_number(v) for v in text.replace(",", " ").split()]
    if len(vals) != 8 or not all(math.isfinite(v) for v in vals):
        raise UsageError("--guess takes 8 finite numbers: theta psi L1 L2 theta' psi' L1' L2'")
    return np.array(vals)


def cmd_gait(a: argparse.Namespace) -> int:
    from .gait import find_gait
    params = _params(a)
    g = find_gait(params, guess=_guess(a.guess))
    if a.json:
        print(json.dumps(g.as_dict()))
        return 0
    print(format_gait(g))
    return 0


def format_gait(g) -> str:
    p = g.params
    head = f"foot ra={p.ra:.4g} m rb={p.rb:.4g} m, slope {p.slope_deg:.4g} deg"
    if not g.found:
        return f"{head}: no gait ({g.status.name.lower()}): {g.message}"
    eig = ", ".join(f"{abs(z):.4f}" for z in g.eigenvalues[:3])
    return "\n".join([
        f"{head}: {'STABLE' if g.stable else 'UNSTABLE'} gait",
        f"  velocity        {g.velocity:.4f} m/s",
        f"  step length     {g.step_length:.4f} m",
        f"  step period     {g.step_period:.4f} s",
        f"  COT             {g.cot:.6f}   (sin|a| = {g.cot_limit:.6f})",
        f"  max |eig|       {g.max_abs_eigenvalue:.4f}   (largest: {eig})",
        f"  peak GRF        {g.peak_grf:.1f} N = {g.peak_grf_normalized:.3f} body weights (leading foot, double stance)",
        f"  friction needed {g.required_friction:.3f}",
        f"  losses/step     dampers {g.damper_loss:.3f} J, impact {g.impact_loss:.3f} J",
        f"  Newton          {g.iterations} iterations, residual {g.residual:.2e}",
        "  fixed point     " + " ".join(f"{v:.6f}" for v in g.fixed_point),
    ])


def cmd_simulate(a: argparse.Namespace) -> int:
    from .gait import find_gait
    from .simulate import simulate
    params = _params(a)
    if a.steps < 1 or a.steps > 10000:
        raise UsageError(f"--steps must be between 1 and 10000, got {a.steps}")
    x0 = _guess(a.x0)
    if x0 is None:
        g = find_gait(params)
        if not g.found:
            print(f"no gait to start from: {g.message}", file=sys.stderr)
            return 1
        x0 = g.fixed_point + a.perturb * np.array([1, 1, 0, 0, 1, 1, 0, 0], dtype=float)
    tr = simulate(params, x0, a.steps, rate_hz=a.rate_hz)
    from . import timeseries
    path = timeseries.save(tr, a.out, a.rate_hz)
    print(f"{len(tr.steps)} steps, {tr.t[-1] if len(tr.t) else 0:.3f} s simulated, {len(tr.t)} samples -> {path}"
          + ("" if tr.status == 0 else f" (stopped: {tr.message})"))
    return 0


class Progress:
    """done/total, rate and time left: a bar redrawn in place on a terminal, plain lines otherwise."""

    def __init__(self, label: str, stream=None, every_s: float = 5.0):
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = None
        self.last = 0.0
        self.every_s = every_s
        self.start_done = 0

    def __call__(self, done: int, total: int) -> None:
        import time
        now = time.monotonic()
        if (done, total) == getattr(self, "_last", None):
            return                      # nothing new to say
        self._last = (done, total)
        if self.t0 is None:
            self.t0, self.start_done = now, done
        el = now - self.t0
        rate = (done - self.start_done) / el if el > 0 else 0.0
        left = (total - done) / rate if rate > 0 else float("nan")
        eta = f"{int(left // 60)}:{int(left % 60):02d}" if math.isfinite(left) else "--:--"
        if self.tty:
            w = 30
            fill = int(w * done / max(total, 1))
            self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (w - fill)}] {done}/{total} {rate:5.1f}/s  left {eta} ")
            if done >= total:
                self.stream.write("\n")
            self.stream.flush()
        elif done >= total or now - self.last >= self.every_s or done == self.start_done:
            self.stream.write(f"{self.label}: {done}/{total} done, {rate:.1f}/s, {eta} left\n")
            self.stream.flush()
            self.last = now


def cmd_sweep(a: argparse.Namespace) -> int:
    import pathlib

    from . import bags, records, sweep
    ra = sweep.parse_range(a.ra)
    rb = sweep.parse_range(a.rb)
    slopes_deg = a.slope_deg or [-2.0]
    slopes = [math.radians(d) for d in slopes_deg]
    base = Params(M=a.M, m=a.m, l=a.l, k=a.k, b=a.b, Lnat=a.lnat, leg_ref=a.leg_ref)
    sweep.plan(ra, rb, slopes, base)                 # validates every point before any work
    if a.workers is not None and not 1 <= a.workers <= 256:
        raise UsageError(f"--workers must be between 1 and 256, got {a.workers}")
    if a.ros:
        from rollover_ros.sweep_client import run_ros_sweep   # needs the ROS wheels
        return run_ros_sweep(ra, rb, slopes, base, a.out, gait_servers=a.workers or 2, progress=Progress("sweep"))
    out = pathlib.Path(a.out)
    done = {}
    if out.exists():
        rows = bags.read_gaits(out)
        done = {sweep.key_of(r["ra"], r["rb"], r["slope"]): records.gait_from_row(r, base) for r in rows
                if r["status"] != int(records.Status.CANCELLED)}
        print(f"resuming {out}: {len(done)} results already there", file=sys.stderr)
    info = sweep.sweep_info(ra, rb, slopes, base)
    import time
    t0 = time.perf_counter()
    with bags.BagWriter(out, resume=out.exists(), metadata={"rollover_sweep": info}) as bag:
        bag.write(bags.SWEEP_INFO_TOPIC, bags.SWEEP_INFO_TYPE, {"data": info}, time.time_ns())

        def on_result(task, g):
            ns = time.time_ns()
            bag.write(bags.GAIT_TOPIC, bags.GAIT_TYPE, records.gait_result(g, ns), ns)

        results = sweep.run_sweep(ra, rb, slopes, base, workers=a.workers, on_result=on_result,
                                  progress=Progress("sweep"), done=done)
    wall = time.perf_counter() - t0
    found = sum(g.found for g in results.values())
    stable = sum(g.stable for g in results.values())
    print(f"{len(results)} shapes x slopes: {found} gaits found, {stable} stable, "
          f"{len(results) - found} without a gait; {wall:.1f} s -> {out}")
    return 0


def cmd_analyze(a: argparse.Namespace) -> int:
    import pathlib

    from .analysis import analyze
    for b in a.bags:
        if not pathlib.Path(b).exists():
            raise UsageError(f"no such bag: {b}")
    res = analyze([pathlib.Path(b) for b in a.bags], pathlib.Path(a.out), velocity=a.velocity)
    for f in res.get("pngs", []) + res.get("csv", []):
        print(f)
    return 0


def cmd_animate(a: argparse.Namespace) -> int:
    import pathlib

    from .animate import animate
    if not pathlib.Path(a.bag).exists():
        raise UsageError(f"no such bag: {a.bag}")
    print(animate(pathlib.Path(a.bag), pathlib.Path(a.out), steps=a.steps, fps=a.fps))
    return 0


def cmd_bag(a: argparse.Namespace) -> int:
    import pathlib

    from . import bags
    if not pathlib.Path(a.bag).exists():
        raise UsageError(f"no such bag: {a.bag}")
    if a.action == "repair":
        print(bags.repair(a.bag))
    else:
        info = bags.bag_info(a.bag)
        print(json.dumps(info, indent=2, default=str))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="rollover", description="Passive compliant biped on semielliptical feet.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    g = sub.add_parser("gait", help="find the gait (fixed point) of one foot shape")
    _add_biped(g)
    g.add_argument("--guess", help="8 numbers: initial state theta psi L1 L2 and rates (default: continuation from the nominal gait)")
    g.add_argument("--json", action="store_true", help="print one JSON object")
    g.set_defaults(func=cmd_gait)
    s = sub.add_parser("simulate", help="walk N steps and write the time series")
    _add_biped(s)
    s.add_argument("--steps", type=int, default=10)
    s.add_argument("--rate-hz", type=_number, default=1000.0, help="sample rate of simulated time (1000)")
    s.add_argument("--x0", help="8 numbers: start state (default: the gait's fixed point)")
    s.add_argument("--perturb", type=_number, default=0.0, help="added to the angles and angular rates of the fixed point (rad, rad/s)")
    s.add_argument("--out", required=True, help="output: a bag directory, or a .npz / .csv file")
    s.set_defaults(func=cmd_simulate)
    w = sub.add_parser("sweep", help="gaits over a grid of foot shapes and slopes, into a bag")
    _add_biped(w, slopes=True)
    w.set_defaults(ra="0.02:0.40:10", rb="0.02:0.40:10")
    for act in w._actions:
        if act.dest in ("ra", "rb"):
            act.type = str
            act.help = "grid start:stop:N (m) or a comma-separated list"
    w.add_argument("--slope-deg", type=_number, action="append", help="slope in degrees; repeat for several (-2)")
    w.add_argument("--out", required=True, help="bag directory (an existing one is resumed: done shapes are skipped)")
    w.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core); with --ros, gait servers")
    w.add_argument("--ros", action="store_true", help="run through the ROS 2 nodes (gait servers + sweep manager)")
    w.set_defaults(func=cmd_sweep)
    z = sub.add_parser("analyze", help="figures and tables from sweep and simulate bags")
    z.add_argument("bags", nargs="+")
    z.add_argument("--out", required=True, help="output directory for PNG and CSV files")
    z.add_argument("--velocity", type=_number, default=0.6, help="target forward velocity of Fig. 7, m/s (0.6)")
    z.set_defaults(func=cmd_analyze)
    n = sub.add_parser("animate", help="draw the walker from a simulate bag into a GIF")
    n.add_argument("bag")
    n.add_argument("--out", required=True, help="walk.gif")
    n.add_argument("--steps", type=int, default=None)
    n.add_argument("--fps", type=int, default=30)
    n.set_defaults(func=cmd_animate)
    bg = sub.add_parser("bag", help="bag tools: info, repair")
    bg.add_argument("action", choices=("info", "repair"))
    bg.add_argument("bag")
    bg.set_defaults(func=cmd_bag)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return int(args.func(args))
    except (UsageError, ParameterError, ValueError) as e:
        print(f"rollover: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rollover: interrupted", file=sys.stderr)
        return 130
    except OSError as e:
        print(f"rollover: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
