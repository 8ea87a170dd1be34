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
    path = timeseries.save(tr, a.out)
    print(f"{len(tr.steps)} steps, {tr.t[-1] if len(tr.t) else 0:.3f} s simulated, {len(tr.t)} samples -> {path}"
          + ("" if tr.status == 0 else f" (stopped: {tr.message})"))
    return 0


def cmd_not_yet(a: argparse.Namespace) -> int:
    raise UsageError(f"'{a.command}' is not available in this build")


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
