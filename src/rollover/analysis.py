"""Offline analysis of rollover bags: the paper's Fig. 4 to Fig. 7 as PNGs, a CSV table, and
checks of the paper's claims (sec. III) computed from the data. ROS-free.

- A sweep bag (GaitResults on ``/rollover/gait_results``) gives, per slope, Fig. 4: maps over
  the foot shape (ra on x, rb on y, m) of max |eigenvalue|, forward velocity, COT and peak
  leading-foot normal force in double stance; and over all its slopes Fig. 7: the contour of one
  forward velocity per slope, labelled with the slope's COT.
- A simulate bag (``/walker/energy``, ``/walker/events``, ``/rollover/sim_info``) gives Fig. 5
  (energy components and their sum over time, heel strikes marked) and Fig. 6 (cumulative COT
  over steps converging to sin|a|).

``analyze(bags, out_dir)`` writes them all and returns the file paths and a JSON-ready summary.
Units: SI (m, m/s, s, N, J); slopes are stored in rad and shown in degrees.
"""
from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .bags import GAIT_TOPIC, bag_info, gait_key, read_gaits, read_messages

__all__ = [
    "CSV_COLUMNS",
    "analyze",
    "bag_kind",
    "energy_series",
    "fig4_figure",
    "fig5_figure",
    "fig6_figure",
    "fig7_contours",
    "fig7_figure",
    "gait_table",
    "read_csv",
    "sim_summary",
    "slope_grid",
    "sweep_claims",
    "write_csv",
]

ENERGY_TOPIC = "/walker/energy"
EVENTS_TOPIC = "/walker/events"
SIM_INFO_TOPIC = "/rollover/sim_info"
HEEL_STRIKE, TOE_OFF, FALL, RESET = 0, 1, 2, 3
DPI = 120
_GREY = "0.78"           # cells where no gait was found

# (CSV column, flat-record key, kind); kinds: f float, b bool, i int, s str
_CSV_SPEC: list[tuple[str, str, str]] = [
    ("ra_m", "ra", "f"),
    ("rb_m", "rb", "f"),
    ("slope_deg", "slope_deg", "f"),
    ("found", "found", "b"),
    ("stable", "stable", "b"),
    ("status_name", "status_name", "s"),
    ("velocity_mps", "velocity", "f"),
    ("step_length_m", "step_length", "f"),
    ("step_period_s", "step_period", "f"),
    ("cot", "cot", "f"),
    ("sin_abs_slope", "sin_abs_slope", "f"),
    ("peak_grf_n", "peak_grf", "f"),
    ("peak_grf_bw", "peak_grf_normalized", "f"),
    ("required_friction", "required_friction", "f"),
    ("max_abs_eigenvalue", "max_abs_eigenvalue", "f"),
    ("iterations", "iterations", "i"),
    ("residual", "residual", "f"),
    ("message", "message", "s"),
]
CSV_COLUMNS = [c for c, _, _ in _CSV_SPEC]
_NUMERIC = ("ra", "rb", "slope", "velocity", "step_length", "step_period", "cot", "peak_grf",
            "peak_grf_normalized", "required_friction", "max_abs_eigenvalue", "residual")


# --------------------------------------------------------------------------------------
# The gait table
# --------------------------------------------------------------------------------------


def _paths(bag_paths: str | Path | Iterable[str | Path]) -> list[Path]:
    if isinstance(bag_paths, (str, Path)):
        return [Path(bag_paths)]
    return [Path(p) for p in bag_paths]


def _float(v: Any) -> float:
    try:
        return math.nan if v is None else float(v)
    except (TypeError, ValueError):
        return math.nan


def gait_table(bag_paths: str | Path | Iterable[str | Path]) -> dict[str, Any]:
    """Every GaitResult of the bags, one per (ra, rb, slope) (the last one read wins, bags in
    the order given), sorted by slope (steepest first), ra, rb.

    Returns columns as numpy arrays (ra, rb, slope [rad], slope_deg, sin_abs_slope, found,
    stable, status, status_name, message, velocity, step_length, step_period, cot, peak_grf,
    peak_grf_normalized, required_friction, max_abs_eigenvalue, iterations, residual) and
    ``rows``: the flat records (``rollover.bags.flatten_gait``) plus slope_deg and sin_abs_slope.
    """
    latest: dict[tuple[float, float, float], dict[str, Any]] = {}
    for path in _paths(bag_paths):
        for row in read_gaits(path):
            key = gait_key(row["ra"], row["rb"], row["slope"])
            latest.pop(key, None)           # re-insert: last wins, and keeps read order last
            latest[key] = row
    rows = sorted(latest.values(), key=lambda r: (float(r["slope"]), float(r["ra"]), float(r["rb"])))
    for r in rows:
        r["slope_deg"] = math.degrees(float(r["slope"]))
        r["sin_abs_slope"] = abs(math.sin(float(r["slope"])))
    table: dict[str, Any] = {"rows": rows}
    for name in (*_NUMERIC, "slope_deg", "sin_abs_slope"):
        table[name] = np.array([_float(r.get(name)) for r in rows], dtype=float)
    table["found"] = np.array([bool(r.get("found")) for r in rows], dtype=bool)
    table["stable"] = np.array([bool(r.get("stable")) for r in rows], dtype=bool)
    table["status"] = np.array([int(r.get("status") or 0) for r in rows], dtype=int)
    table["iterations"] = np.array([int(r.get("iterations") or 0) for r in rows], dtype=int)
    table["status_name"] = np.array([str(r.get("status_name", "")) for r in rows], dtype=object)
    table["message"] = np.array([str(r.get("message", "")) for r in rows], dtype=object)
    return table


def _csv_cell(value: Any, kind: str) -> str:
    if kind == "b":
        return "true" if bool(value) else "false"
    if kind == "i":
        return str(int(value))
    if kind == "s":
        return str(value).replace("\r", " ").replace("\n", " ")
    v = _float(value)
    return "" if not math.isfinite(v) else repr(v)   # repr: exact round trip; empty = no value


def write_csv(table: Mapping[str, Any], path: str | Path) -> Path:
    """One row per gait (columns CSV_COLUMNS); missing numbers are empty cells."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in table["rows"]:
            w.writerow([_csv_cell(r.get(key), kind) for _, key, kind in _CSV_SPEC])
    return path


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a CSV written by ``write_csv`` back into typed rows (CSV column names)."""
    kinds = {c: k for c, _, k in _CSV_SPEC}
    out = []
    with open(path, newline="", encoding="utf-8") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = {}
            for col, text in raw.items():
                kind = kinds.get(col, "s")
                if kind == "f":
                    row[col] = float(text) if text != "" else math.nan
                elif kind == "b":
                    row[col] = text.strip().lower() == "true"
                elif kind == "i":
                    row[col] = int(text)
                else:
                    row[col] = text
            out.append(row)
    return out


# --------------------------------------------------------------------------------------
# Grids over (ra, rb)
# --------------------------------------------------------------------------------------


def _unique(values: np.ndarray, ndigits: int = 9) -> np.ndarray:
    return np.array(sorted({round(float(v), ndigits) for v in values}), dtype=float)


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around (possibly non-uniform) sorted centres."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.01, c[0] + 0.01])
    mid = 0.5 * (c[1:] + c[:-1])
    lo = c[0] - (mid[0] - c[0])
    if c[0] >= 0:            # radii: no cell reaches below zero
        lo = max(lo, 0.0)
    return np.concatenate([[lo], mid, [c[-1] + (c[-1] - mid[-1])]])


def slope_values(table: Mapping[str, Any]) -> list[float]:
    """The slopes of a table (rad), steepest first (each as stored, not rounded)."""
    seen: dict[float, float] = {}
    for s in table["slope"]:
        seen.setdefault(round(float(s), 11), float(s))
    return [seen[k] for k in sorted(seen)]


def slope_grid(table: Mapping[str, Any], slope: float) -> dict[str, Any]:
    """One slope's gaits on the rectilinear grid of its unique ra and rb values.

    Arrays are (n_rb, n_ra) (rows rb, columns ra); ``computed`` marks grid points present in the
    bag, ``found`` those with a gait; quantities are NaN where there is no gait."""
    sel = np.isclose(table["slope"], slope, rtol=0, atol=1e-11)
    ra_v, rb_v = _unique(table["ra"][sel]), _unique(table["rb"][sel])
    shape = (rb_v.size, ra_v.size)
    grid: dict[str, Any] = {"slope": float(slope), "slope_deg": math.degrees(slope), "ra": ra_v, "rb": rb_v,
                            "computed": np.zeros(shape, bool), "found": np.zeros(shape, bool),
                            "stable": np.zeros(shape, bool), "status_name": np.full(shape, "", dtype=object)}
    names = ("velocity", "step_length", "step_period", "cot", "peak_grf", "peak_grf_normalized",
             "required_friction", "max_abs_eigenvalue")
    for n in names:
        grid[n] = np.full(shape, np.nan)
    for idx in np.flatnonzero(sel):
        i = int(np.argmin(np.abs(ra_v - table["ra"][idx])))
        j = int(np.argmin(np.abs(rb_v - table["rb"][idx])))
        grid["computed"][j, i] = True
        grid["status_name"][j, i] = table["status_name"][idx]
        if table["found"][idx]:
            grid["found"][j, i] = True
            grid["stable"][j, i] = bool(table["stable"][idx])
            for n in names:
                grid[n][j, i] = table[n][idx]
    grid["RA"], grid["RB"] = np.meshgrid(ra_v, rb_v)
    return grid


def _diag_tolerance(grid: Mapping[str, Any]) -> float:
    steps = np.concatenate([np.diff(grid["ra"]), np.diff(grid["rb"])])
    steps = steps[steps > 0]
    return 0.25 * float(steps.min()) if steps.size else 1e-9


def _regions(grid: Mapping[str, Any]) -> dict[str, np.ndarray]:
    d = grid["RB"] - grid["RA"]
    tol = _diag_tolerance(grid)
    c = grid["computed"]
    return {"diagonal": c & (np.abs(d) <= tol), "pointy_rb_gt_ra": c & (d > tol), "flat_ra_gt_rb": c & (d < -tol)}


def _bilinear(ra_v: np.ndarray, rb_v: np.ndarray, Z: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of Z (n_rb, n_ra) on a rectilinear grid at points (x=ra, y=rb)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if ra_v.size < 2 or rb_v.size < 2:
        return np.full(x.shape, np.nan)
    i = np.clip(np.searchsorted(ra_v, x) - 1, 0, ra_v.size - 2)
    j = np.clip(np.searchsorted(rb_v, y) - 1, 0, rb_v.size - 2)
    tx = np.clip((x - ra_v[i]) / (ra_v[i + 1] - ra_v[i]), 0, 1)
    ty = np.clip((y - rb_v[j]) / (rb_v[j + 1] - rb_v[j]), 0, 1)
    return ((1 - tx) * (1 - ty) * Z[j, i] + tx * (1 - ty) * Z[j, i + 1]
            + (1 - tx) * ty * Z[j + 1, i] + tx * ty * Z[j + 1, i + 1])


def _stability_field(grid: Mapping[str, Any]) -> np.ndarray:
    """max |eigenvalue| with no-gait cells counted as unstable (for the stable-region limit)."""
    eig = np.array(grid["max_abs_eigenvalue"], dtype=float)
    fill = max(2.0, float(np.nanmax(eig)) if np.isfinite(eig).any() else 2.0)
    eig[~grid["found"] & grid["computed"]] = fill
    return eig


# --------------------------------------------------------------------------------------
# Claims (paper sec. III) computed from a slope's grid
# --------------------------------------------------------------------------------------


def _num(v: Any) -> Any:
    """JSON-ready: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def _spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return None
    from scipy.stats import spearmanr
    return _num(float(spearmanr(x[ok], y[ok]).statistic))


def _trend(grid: Mapping[str, Any], Z: np.ndarray) -> dict[str, Any]:
    """How Z changes with ra and with rb over the grid: rank correlations, mean gradients
    (finite differences between neighbouring gaits; per m) and their mean magnitudes."""
    out: dict[str, Any] = {}
    out["spearman_ra"] = _spearman(grid["RA"].ravel(), Z.ravel())
    out["spearman_rb"] = _spearman(grid["RB"].ravel(), Z.ravel())
    if grid["ra"].size >= 2 and grid["rb"].size >= 2:
        dz_drb, dz_dra = np.gradient(Z, grid["rb"], grid["ra"])
        out["mean_d_dra"] = _num(float(np.nanmean(dz_dra))) if np.isfinite(dz_dra).any() else None
        out["mean_d_drb"] = _num(float(np.nanmean(dz_drb))) if np.isfinite(dz_drb).any() else None
        a = float(np.nanmean(np.abs(dz_dra))) if np.isfinite(dz_dra).any() else math.nan
        b = float(np.nanmean(np.abs(dz_drb))) if np.isfinite(dz_drb).any() else math.nan
        out["mean_abs_d_dra"], out["mean_abs_d_drb"] = _num(a), _num(b)
        out["ra_over_rb_sensitivity"] = _num(a / b) if b > 0 else None
    else:
        out.update(mean_d_dra=None, mean_d_drb=None, mean_abs_d_dra=None, mean_abs_d_drb=None,
                   ra_over_rb_sensitivity=None)
    regions = _regions(grid)
    for name, mask in regions.items():
        vals = Z[mask & np.isfinite(Z)]
        out[f"mean_{name}"] = _num(float(vals.mean())) if vals.size else None
    return out


def sweep_claims(grid: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers behind issue 4's list of claims for one slope (JSON-ready)."""
    sin_a = abs(math.sin(grid["slope"]))
    regions = _regions(grid)
    stab: dict[str, Any] = {}
    for name, mask in regions.items():
        n = int(mask.sum())
        stab[name] = {"n": n, "n_found": int((mask & grid["found"]).sum()),
                      "n_stable": int((mask & grid["stable"]).sum()),
                      "fraction_stable": _num(float((mask & grid["stable"]).sum() / n)) if n else None,
                      "mean_max_abs_eigenvalue": _num(float(np.nanmean(grid["max_abs_eigenvalue"][mask])))
                      if (mask & grid["found"]).any() else None}
    cot = grid["cot"]
    rel = np.abs(cot / sin_a - 1.0)
    st, fd = grid["stable"], grid["found"]
    failures = Counter(str(s) for s in grid["status_name"][grid["computed"] & ~fd])
    trends = {n: _trend(grid, grid[n]) for n in ("velocity", "peak_grf_normalized", "step_length",
                                                 "step_period", "max_abs_eigenvalue")}
    return {
        "slope_deg": _num(grid["slope_deg"]),
        "sin_abs_slope": sin_a,
        "grid": {"ra_m": [float(v) for v in grid["ra"]], "rb_m": [float(v) for v in grid["rb"]]},
        "n_points": int(grid["computed"].sum()), "n_found": int(fd.sum()), "n_stable": int(st.sum()),
        "failures": dict(failures),
        "stability": stab,
        "trends": trends,
        "ra_dominates": {n: (None if t["ra_over_rb_sensitivity"] is None else bool(t["ra_over_rb_sensitivity"] > 1))
                         for n, t in trends.items()},
        "cot": {"sin_abs_slope": sin_a,
                "n_stable": int(st.sum()),
                "max_rel_dev_stable": _num(float(np.nanmax(rel[st]))) if st.any() else None,
                "max_rel_dev_found": _num(float(np.nanmax(rel[fd]))) if fd.any() else None,
                "median_stable": _num(float(np.nanmedian(cot[st]))) if st.any() else None,
                "within_1pct": bool(np.nanmax(rel[st]) <= 0.01) if st.any() else None},
    }


# --------------------------------------------------------------------------------------
# Fig. 4
# --------------------------------------------------------------------------------------


def _new_figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w, h), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _nogait_cells(ax, grid, ex, ey) -> None:
    """Grey hatched cells where the bag holds a point but no gait was found; dotted white cells
    where the grid has no point at all (not computed)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle
    for mask, fc, ec, hatch in ((grid["computed"] & ~grid["found"], _GREY, "0.45", "///"),
                                (~grid["computed"], "white", "0.75", "..")):
        jj, ii = np.nonzero(mask)
        if ii.size:
            cells = [Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j]) for j, i in zip(jj, ii, strict=True)]
            ax.add_collection(PatchCollection(cells, facecolor=fc, edgecolor=ec, hatch=hatch, lw=0.0, zorder=1))


def _map_panel(fig, ax, grid, Z, *, cmap, norm, title, cbar_label, extend="neither"):
    ex, ey = _edges(grid["ra"]), _edges(grid["rb"])
    ax.set_facecolor("white")                       # not computed: white
    _nogait_cells(ax, grid, ex, ey)
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(Z), cmap=cmap, norm=norm, shading="flat", rasterized=True,
                         zorder=2)
    cb = fig.colorbar(mesh, ax=ax, extend=extend, fraction=0.046, pad=0.03)
    cb.set_label(cbar_label)
    lo, hi = min(ex[0], ey[0]), max(ex[-1], ey[-1])
    ax.plot([lo, hi], [lo, hi], color="k", ls=(0, (5, 4)), lw=1.0, zorder=4)
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    ax.set_aspect("equal")
    ax.set_xlabel(r"$r_a$ (m), foot length (semi-axis across the leg)")
    ax.set_ylabel(r"$r_b$ (m), foot height (along the leg)")
    ax.set_title(title, fontsize=11)
    return mesh, cb


def _stable_limit(ax, grid):
    if grid["ra"].size < 2 or grid["rb"].size < 2:
        return
    field = _stability_field(grid)
    if np.nanmin(field) < 1.0 < np.nanmax(field):
        ax.contour(grid["ra"], grid["rb"], np.ma.masked_invalid(field), levels=[1.0], colors="k",
                   linewidths=2.0, zorder=5)


def fig4_figure(grid: Mapping[str, Any], velocity: float = 0.6):
    """Fig. 4 for one slope: a 2x2 figure of maps over (ra, rb). Returns the Figure."""
    from matplotlib.colors import Normalize, TwoSlopeNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    sin_a = abs(math.sin(grid["slope"]))
    fig = _new_figure(12.0, 10.6)
    axes = fig.subplots(2, 2)
    fd = grid["found"]

    # stability: blue stable, red unstable, white at |eig| = 1
    eig = grid["max_abs_eigenvalue"]
    emax = float(np.nanmax(eig)) if np.isfinite(eig).any() else 1.5
    vmax = max(1.5, min(emax, 4.0))
    vmin = min(0.0, float(np.nanmin(eig))) if np.isfinite(eig).any() else 0.0
    _map_panel(fig, axes[0, 0], grid, eig, cmap="RdBu_r", norm=TwoSlopeNorm(1.0, vmin, vmax),
               title=r"Stability: max $|\lambda|$ of the step map (stable < 1)",
               cbar_label=r"max $|\lambda|$ (dimensionless)", extend="max" if emax > vmax else "neither")
    ax = axes[0, 0]

    v = grid["velocity"]
    vlo, vhi = (float(np.nanmin(v)), float(np.nanmax(v))) if np.isfinite(v).any() else (0.0, 1.0)
    _map_panel(fig, axes[0, 1], grid, v, cmap="viridis", norm=Normalize(vlo, vhi),
               title="Forward velocity $v_x$ (along the slope)", cbar_label="$v_x$ (m/s)")
    if grid["ra"].size >= 2 and grid["rb"].size >= 2 and vlo < velocity < vhi:
        cs = axes[0, 1].contour(grid["ra"], grid["rb"], np.ma.masked_invalid(v), levels=[velocity],
                                colors="white", linewidths=1.3, linestyles="-", zorder=5)
        axes[0, 1].clabel(cs, fmt=lambda x: f"{x:g} m/s", fontsize=8, colors="white")

    cot = grid["cot"]
    rel = np.abs(cot[fd] / sin_a - 1.0)
    rel_text = f"max |COT/sin|a| − 1| = {np.nanmax(rel):.1e}" if np.isfinite(rel).any() else "no gaits"
    _map_panel(fig, axes[1, 0], grid, cot, cmap="viridis", norm=Normalize(sin_a * 0.99, sin_a * 1.01),
               title=f"Cost of transport (colour range sin|a| ± 1%)\n{rel_text}",
               cbar_label=f"COT (dimensionless); sin|a| = {sin_a:.4f}", extend="both")

    f = grid["peak_grf_normalized"]
    flo, fhi = (float(np.nanmin(f)), float(np.nanmax(f))) if np.isfinite(f).any() else (0.0, 1.0)
    _map_panel(fig, axes[1, 1], grid, f, cmap="inferno", norm=Normalize(flo, fhi),
               title="Peak impact force: leading-foot normal force\nin double stance",
               cbar_label=r"peak force (body weights $M_{tot}\,g$)")

    for ax in axes.ravel():
        _stable_limit(ax, grid)

    n_pts, n_found, n_stable = int(grid["computed"].sum()), int(fd.sum()), int(grid["stable"].sum())
    fails = Counter(str(s).lower() for s in grid["status_name"][grid["computed"] & ~fd])
    handles = [Line2D([], [], color="k", lw=2.0, label=r"limit of the stable region ($|\lambda|_{max}=1$; no-gait cells count as unstable)"),
               Line2D([], [], color="k", lw=1.0, ls=(0, (5, 4)), label=r"circular feet $r_a = r_b$"),
               Patch(fc=_GREY, ec="0.45", hatch="///", label="no gait found" + (
                   " (" + ", ".join(f"{k} ×{n}" for k, n in fails.most_common()) + "; reason per point in the CSV)"
                   if fails else " (none on this grid)"))]
    if (~grid["computed"]).any():
        handles.append(Patch(fc="white", ec="0.6", hatch="..", label="not computed (no point in the bag)"))
    fig.legend(handles=handles, loc="lower center", ncol=3 if len(handles) <= 3 else 2, fontsize=9,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    fig.suptitle(f"Fig. 4 — passive gaits over foot shape on slope a = {grid['slope_deg']:.3g}°  "
                 f"({len(grid['ra'])}×{len(grid['rb'])} grid: {n_pts} points, {n_found} gaits found, "
                 f"{n_stable} stable)", fontsize=12, y=0.985)
    fig.text(0.5, 0.945, r"above the diagonal: pointy feet ($r_b > r_a$);  below it: flattened feet ($r_a > r_b$);"
             r"  $r_a = r_b = 0$: point feet", ha="center", fontsize=9.5, color="0.25")
    fig.subplots_adjust(left=0.07, right=0.95, top=0.91, bottom=0.1, wspace=0.28, hspace=0.28)
    return fig


# --------------------------------------------------------------------------------------
# Fig. 7
# --------------------------------------------------------------------------------------


def _densify(seg: np.ndarray, ds: float) -> np.ndarray:
    out = [seg[:1]]
    for p, q in zip(seg[:-1], seg[1:], strict=False):
        n = max(1, int(math.ceil(np.hypot(*(q - p)) / ds)))
        t = np.linspace(0, 1, n + 1)[1:, None]
        out.append(p + t * (q - p))
    return np.concatenate(out)


def _row_crossings(grid: Mapping[str, Any], level: float) -> dict[float, float]:
    """For each rb row: the ra where the velocity first crosses `level` (linear interpolation
    between neighbouring found gaits along ra)."""
    out = {}
    for j, rb in enumerate(grid["rb"]):
        v = grid["velocity"][j]
        for i in range(len(v) - 1):
            a, b = v[i], v[i + 1]
            if np.isfinite(a) and np.isfinite(b) and (a - level) * (b - level) <= 0 and a != b:
                t = (level - a) / (b - a)
                out[round(float(rb), 9)] = float(grid["ra"][i] + t * (grid["ra"][i + 1] - grid["ra"][i]))
                break
    return out


def fig7_contours(grid: Mapping[str, Any], velocity: float = 0.6) -> dict[str, Any]:
    """The vx = velocity contour of one slope's velocity map, over found gaits (stable or not).

    Returns segments (list of (n, 2) arrays of (ra, rb), densified), per-vertex stability along
    them, the slope's COT (median over its stable gaits, else over found gaits, else sin|a|),
    and the contour's arc-length weighted mean ra and rb."""
    import contourpy

    sin_a = abs(math.sin(grid["slope"]))
    st, fd = grid["stable"], grid["found"]
    cots = grid["cot"][st] if st.any() else grid["cot"][fd]
    cot = float(np.nanmedian(cots)) if np.isfinite(cots).any() else sin_a
    res: dict[str, Any] = {"slope": grid["slope"], "slope_deg": grid["slope_deg"], "sin_abs_slope": sin_a,
                           "cot": cot, "cot_label": f"COT={cot:.4f}", "velocity": velocity, "segments": [],
                           "stable": [], "has_contour": False}
    v = grid["velocity"]
    res["velocity_range"] = ([float(np.nanmin(v)), float(np.nanmax(v))] if np.isfinite(v).any() else None)
    if grid["ra"].size >= 2 and grid["rb"].size >= 2 and np.isfinite(v).any():
        gen = contourpy.contour_generator(grid["ra"], grid["rb"], np.ma.masked_invalid(v),
                                          line_type=contourpy.LineType.Separate)
        step = 0.1 * float(min(np.diff(grid["ra"]).min(), np.diff(grid["rb"]).min()))
        field = _stability_field(grid)
        for seg in gen.lines(velocity):
            if len(seg) < 2:
                continue
            dense = _densify(np.asarray(seg, float), step)
            res["segments"].append(dense)
            res["stable"].append(_bilinear(grid["ra"], grid["rb"], field, dense[:, 0], dense[:, 1]) < 1.0)
    res["has_contour"] = bool(res["segments"])
    if res["has_contour"]:
        lengths, mra, mrb, sl = [], [], [], []
        for seg, stab in zip(res["segments"], res["stable"], strict=True):
            d = np.hypot(*np.diff(seg, axis=0).T)
            mid = 0.5 * (seg[1:] + seg[:-1])
            lengths.append(d.sum())
            mra.append((d * mid[:, 0]).sum())
            mrb.append((d * mid[:, 1]).sum())
            sl.append((d * (stab[1:] & stab[:-1])).sum())
        L = sum(lengths)
        res["length"] = L
        res["mean_ra"] = sum(mra) / L if L > 0 else float(np.mean(np.concatenate(res["segments"])[:, 0]))
        res["mean_rb"] = sum(mrb) / L if L > 0 else float(np.mean(np.concatenate(res["segments"])[:, 1]))
        res["stable_fraction"] = sum(sl) / L if L > 0 else None
        pts = np.concatenate(res["segments"])
        res["ra_range"] = [float(pts[:, 0].min()), float(pts[:, 0].max())]
        res["rb_range"] = [float(pts[:, 1].min()), float(pts[:, 1].max())]
    res["ra_at_rb"] = _row_crossings(grid, velocity)
    return res


def _fig7_summary(contours: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    per = []
    for c in contours:
        per.append({k: _num(c.get(k)) if not isinstance(c.get(k), (list, dict)) else c.get(k)
                    for k in ("slope_deg", "sin_abs_slope", "cot", "cot_label", "has_contour", "mean_ra",
                              "mean_rb", "stable_fraction", "ra_range", "rb_range", "velocity_range")})
        per[-1]["ra_at_rb"] = {f"{rb:.6g}": ra for rb, ra in c["ra_at_rb"].items()}
    # shallower slope (lower COT) -> larger ra? compare by mean ra and row by row at shared rb
    with_c = sorted([c for c in contours if c["has_contour"]], key=lambda c: abs(c["slope"]))
    out: dict[str, Any] = {"velocity": contours[0]["velocity"] if contours else None, "slopes": per}
    if len(with_c) >= 2:
        means = [c["mean_ra"] for c in with_c]
        out["mean_ra_by_shallowness"] = [{"slope_deg": _num(c["slope_deg"]), "mean_ra": _num(c["mean_ra"])} for c in with_c]
        out["shallower_has_larger_mean_ra"] = bool(all(a > b for a, b in zip(means[:-1], means[1:], strict=False)))
        pairs, agree, diffs = 0, 0, []
        for s, t in zip(with_c[:-1], with_c[1:], strict=False):   # s shallower than t
            for rb in set(s["ra_at_rb"]) & set(t["ra_at_rb"]):
                pairs += 1
                agree += s["ra_at_rb"][rb] > t["ra_at_rb"][rb]
                diffs.append(s["ra_at_rb"][rb] - t["ra_at_rb"][rb])
        out["row_pairs"] = pairs
        out["row_fraction_shallower_larger_ra"] = _num(agree / pairs) if pairs else None
        out["row_mean_ra_shift_m"] = _num(float(np.mean(diffs))) if diffs else None
    else:
        out["shallower_has_larger_mean_ra"] = None
    return out


def fig7_figure(grids: Sequence[Mapping[str, Any]], velocity: float = 0.6):
    """Fig. 7: the vx = velocity contour of each slope over (ra, rb), labelled with its COT.
    Returns (Figure, contours)."""
    from matplotlib.lines import Line2D

    contours = [fig7_contours(g, velocity) for g in grids]
    fig = _new_figure(8.6, 8.4)
    ax = fig.add_axes((0.11, 0.25, 0.8, 0.67))
    ra_all = np.concatenate([g["ra"] for g in grids])
    rb_all = np.concatenate([g["rb"] for g in grids])
    ex, ey = _edges(_unique(ra_all)), _edges(_unique(rb_all))
    lo, hi = min(ex[0], ey[0]), max(ex[-1], ey[-1])
    ax.plot([lo, hi], [lo, hi], color="0.35", ls=(0, (5, 4)), lw=1.0, zorder=1)
    d = lo + 0.93 * (hi - lo)
    ax.annotate(r"circular feet $r_a=r_b$", xy=(d, d), xytext=(-3, 3), textcoords="offset points", color="0.35",
                fontsize=8, ha="right", va="bottom", rotation=45, rotation_mode="anchor")
    from matplotlib import colormaps
    cmap = colormaps["plasma"]
    order = sorted(range(len(contours)), key=lambda k: contours[k]["cot"])
    colours = {k: cmap(0.05 + 0.65 * r / max(1, len(order) - 1)) for r, k in enumerate(order)}
    handles = []
    notes = []
    labels = []
    for k in order:
        c, col = contours[k], colours[k]
        if not c["has_contour"]:
            vr = c["velocity_range"]
            notes.append(f"a = {c['slope_deg']:.3g}° ({c['cot_label']}): no {velocity:g} m/s contour"
                         + (f" (found gaits span {vr[0]:.3f}–{vr[1]:.3f} m/s)" if vr else " (no gaits)"))
            continue
        longest = None
        for seg, stab in zip(c["segments"], c["stable"], strict=True):
            # split into runs of equal stability; neighbouring runs share their end vertex
            cut = np.flatnonzero(stab[1:] != stab[:-1]) + 1
            starts = np.concatenate([[0], cut])
            ends = np.concatenate([cut, [len(seg) - 1]])
            for s0, s1 in zip(starts, ends, strict=True):
                part = seg[s0:s1 + 1]
                ax.plot(part[:, 0], part[:, 1], color=col, lw=2.2, ls="-" if stab[s0] else (0, (4, 2.5)),
                        solid_capstyle="butt", zorder=3)
            if longest is None or len(seg) > len(longest):
                longest = seg
        labels.append((c["cot_label"], longest, col))
        handles.append(Line2D([], [], color=col, lw=2.2,
                              label=f"a = {c['slope_deg']:.3g}°: {c['cot_label']} (sin|a| = {c['sin_abs_slope']:.4f}), "
                                    f"mean $r_a$ = {c['mean_ra']:.3f} m"))
    handles.append(Line2D([], [], color="0.2", lw=2.2, label="solid: stable gaits"))
    handles.append(Line2D([], [], color="0.2", lw=2.2, ls=(0, (4, 2.5)), label=r"dashed: unstable gaits ($|\lambda|_{max}\geq 1$)"))
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    ax.set_aspect("equal")
    ax.grid(True, color="0.9", lw=0.6)
    ax.apply_aspect()                 # the final box, so the label angles follow the drawn curves
    for text, seg, col in labels:     # inline, along the curve (like clabel), 60% along its length
        s_len = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(seg, axis=0).T))])
        i = int(np.searchsorted(s_len, 0.6 * s_len[-1]))
        i = min(max(i, 1), len(seg) - 1)
        p0, p1 = ax.transData.transform(seg[i - 1]), ax.transData.transform(seg[i])
        ang = math.degrees(math.atan2(p1[1] - p0[1], p1[0] - p0[0]))
        ang = ang - 180 if ang > 90 else (ang + 180 if ang < -90 else ang)
        mid = 0.5 * (seg[i - 1] + seg[i])
        ax.text(mid[0], mid[1], text, color=col, fontsize=8.5, fontweight="bold", rotation=ang,
                rotation_mode="anchor", ha="center", va="center", zorder=6,
                bbox=dict(fc="white", ec="none", pad=1.0))
    ax.set_xlabel(r"$r_a$ (m), foot length (semi-axis across the leg)")
    ax.set_ylabel(r"$r_b$ (m), foot height (along the leg)")
    ax.set_title(f"Fig. 7 — foot shapes walking at $v_x$ = {velocity:g} m/s, one contour per slope\n"
                 "labelled with the slope's cost of transport", fontsize=11)
    text = [f"Contours of $v_x$ = {velocity:g} m/s through the velocity maps of found gaits (stable and unstable);",
            "COT = median over the slope's stable gaits (equals sin|a|)."]
    if len(grids) == 1:
        text.append("Only one slope in the data: sweep several slopes (e.g. −1.7°, −2°, −2.2°) to compare.")
    text += notes
    fig.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.06, 0.075), fontsize=8.5, frameon=False)
    fig.text(0.07, 0.012, "\n".join(text), fontsize=8, va="bottom", ha="left", color="0.15")
    return fig, contours


# --------------------------------------------------------------------------------------
# Simulate bags: Fig. 5 and Fig. 6
# --------------------------------------------------------------------------------------


def energy_series(bag: str | Path) -> dict[str, Any]:
    """Energies, events and the simulation header of a simulate bag (or a node recording).

    Returns t (s) and kinetic, elastic, gravitational, dissipated, total (J) arrays; events
    (list of dicts: event, foot, step_index, time); info (sim_info JSON, or {}); impact (J,
    cumulative heel-strike losses: the bag's ``impact`` field if the energy messages have one,
    else recovered from the jumps of ``dissipated`` at the heel strikes, see ``impact_source``)."""
    t, cols = [], {k: [] for k in ("kinetic", "elastic", "gravitational", "dissipated", "total")}
    impact_field: list[float] | None = []
    events, info = [], {}
    for m in read_messages(bag, [ENERGY_TOPIC, EVENTS_TOPIC, SIM_INFO_TOPIC]):
        if m.topic == ENERGY_TOPIC:
            st = m.msg.get("header", {}).get("stamp", {})
            t.append(int(st.get("sec", 0)) + 1e-9 * int(st.get("nanosec", 0)) if st else m.stamp_ns * 1e-9)
            for k in cols:
                cols[k].append(float(m.msg[k]))
            if impact_field is not None:
                if "impact" in m.msg:
                    impact_field.append(float(m.msg["impact"]))
                else:
                    impact_field = None
        elif m.topic == EVENTS_TOPIC:
            events.append({k: m.msg.get(k, math.nan) for k in ("event", "foot", "step_index", "time", "dissipated",
                                                                "hip_x", "impact_loss")})
        elif m.topic == SIM_INFO_TOPIC:
            info = json.loads(m.msg["data"])
    out: dict[str, Any] = {"t": np.array(t)}
    out.update({k: np.array(v) for k, v in cols.items()})
    order = np.argsort(out["t"], kind="stable")
    for k in ("t", *cols):
        out[k] = out[k][order]
    events.sort(key=lambda e: e["time"])
    out["events"], out["info"] = events, info
    hs = [e["time"] for e in events if e["event"] == HEEL_STRIKE]
    hs_ev = [e for e in events if e["event"] == HEEL_STRIKE]
    if hs_ev and all(math.isfinite(e["impact_loss"]) for e in hs_ev):
        # GaitEvent carries each heel strike's impact loss: exact
        out["impact_losses"] = [float(e["impact_loss"]) for e in hs_ev]
        imp = np.zeros_like(out["t"])
        for e in hs_ev:
            imp[out["t"] >= e["time"] - 1e-9] += e["impact_loss"]
        out["impact"] = imp
        out["impact_source"] = "GaitEvent.impact_loss of each heel strike"
    elif impact_field and len(impact_field) == len(t):
        out["impact"] = np.array(impact_field)[order]
        out["impact_source"] = "bag field WalkerEnergy.impact"
        out["impact_losses"] = [float(np.interp(h + 1e-9, out["t"], out["impact"]) - np.interp(h - 1e-9, out["t"], out["impact"]))
                                for h in hs]
    else:
        losses = [_jump(out["t"], out["dissipated"], h) for h in hs]
        out["impact_losses"] = losses
        imp = np.zeros_like(out["t"])
        for h, d in zip(hs, losses, strict=True):
            if math.isfinite(d):
                imp[out["t"] >= h - 1e-9] += d
        out["impact"] = imp
        out["impact_source"] = "recovered from the jumps of 'dissipated' at heel strikes (linear extrapolation of both sides)"
    out["damper"] = out["dissipated"] - out["impact"]
    out["mechanical"] = out["kinetic"] + out["elastic"] + out["gravitational"]
    return out


def _jump(t: np.ndarray, y: np.ndarray, th: float, eps: float = 1e-9) -> float:
    """Jump of y at time th: the first sample at or after th (linearly extrapolated back to th
    from the next one) minus the last two samples before th extrapolated forward to th."""
    at = np.flatnonzero(np.abs(t - th) <= eps)
    before = np.flatnonzero(t < th - eps)
    after = np.flatnonzero(t > th + eps)
    if at.size >= 2:                      # a sample on each side at th itself
        before = np.concatenate([before, at[:1]])
        post_idx = [at[-1]]
    elif at.size == 1:
        post_idx = [at[0]]
    else:
        post_idx = list(after[:2])
    if before.size == 0 or not post_idx:
        return math.nan
    i1 = before[-1]
    pre = y[i1]
    if before.size >= 2 and t[i1] < th - eps:
        i0 = before[-2]
        if t[i1] > t[i0]:
            pre = y[i1] + (y[i1] - y[i0]) / (t[i1] - t[i0]) * (th - t[i1])
    j0 = post_idx[0]
    post = y[j0]
    if t[j0] > th + eps and len(post_idx) >= 2:
        j1 = post_idx[1]
        post = y[j0] - (y[j1] - y[j0]) / (t[j1] - t[j0]) * (t[j0] - th)
    return float(post - pre)


def sim_steps(series: Mapping[str, Any]) -> dict[str, Any]:
    """Per completed step: toe-off time, hip advance, energy lost so far (dampers and impacts,
    from ``dissipated`` at the toe-off), cumulative COT (eq. 30 from the start) and the COT of
    the step alone."""
    info = series["info"]
    params = info.get("params", {})
    mtot = float(params.get("M", 80.0)) + 2.0 * float(params.get("m", 1.296))
    g = float(params.get("g", 9.81))
    slope = float(params.get("slope", math.radians(-2.0)))
    to = [e for e in series["events"] if e["event"] == TOE_OFF]
    reset = [e for e in series["events"] if e["event"] == RESET]
    exact = bool(reset) and all(math.isfinite(e["dissipated"]) and math.isfinite(e["hip_x"]) for e in to + reset[:1])
    if exact:
        # GaitEvent carries the dissipated energy and the hip position at each event: exact
        n = len(to)
        t_to = np.array([e["time"] for e in to])
        lost = np.array([e["dissipated"] for e in to]) - reset[0]["dissipated"]
        dist = np.array([e["hip_x"] for e in to]) - reset[0]["hip_x"]
        lengths = list(np.diff(np.concatenate([[0.0], dist])))
    else:
        # older bags: step lengths from the sim_info header, losses interpolated at the toe-offs
        lengths = [float(v) for v in info.get("step_lengths_m", [])]
        n = min(len(to), len(lengths))
        t_to = np.array([e["time"] for e in to[:n]])
        lost = np.interp(t_to, series["t"], series["dissipated"]) - (series["dissipated"][0] if len(series["t"]) else 0.0)
        dist = np.cumsum(lengths[:n])
    step_lost = np.diff(np.concatenate([[0.0], lost]))
    with np.errstate(invalid="ignore", divide="ignore"):
        cum = lost / (mtot * g * dist)
        per = step_lost / (mtot * g * np.asarray(lengths[:n]))
    return {"step": np.arange(1, n + 1), "t_toe_off": t_to, "step_length": np.asarray(lengths[:n]),
            "lost": lost, "step_lost": step_lost, "cot_cumulative": cum, "cot_step": per,
            "sin_abs_slope": abs(math.sin(slope)), "mtot": mtot, "g": g, "slope": slope}


def fig5_figure(series: Mapping[str, Any], title_extra: str = ""):
    """Fig. 5: kinetic, elastic, gravitational, dissipated energy, and their sum, over time."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    t = series["t"]
    fig = _new_figure(10.0, 11.5)
    axes = fig.subplots(5, 1, sharex=True)
    hs = [e["time"] for e in series["events"] if e["event"] == HEEL_STRIKE]
    to = [e["time"] for e in series["events"] if e["event"] == TOE_OFF]
    falls = [e["time"] for e in series["events"] if e["event"] == FALL]
    panels = [("kinetic", "Kinetic energy $T$", "C0"), ("elastic", "Elastic (leg springs) $V_s$", "C1"),
              ("gravitational", "Gravitational $V_g$", "C2")]
    for ax, (key, label, col) in zip(axes[:3], panels, strict=True):
        ax.plot(t, series[key], color=col, lw=1.2)
        ax.set_ylabel(f"{label}\n(J)", fontsize=9)
    ax = axes[3]
    ax.plot(t, series["dissipated"], color="C3", lw=1.4, label="total lost (dampers + impacts)")
    if np.any(series["impact"] != 0):
        ax.plot(t, series["damper"], color="C4", lw=1.0, ls="--", label="dampers only")
        ax.plot(t, series["impact"], color="C5", lw=1.0, ls=":", label="heel-strike impacts only")
    ax.set_ylabel("Dissipated\n(J)", fontsize=9)
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    ax = axes[4]
    ax.plot(t, series["total"], color="k", lw=1.4, label="sum $T+V_s+V_g+E_{lost}$ (incl. impacts): constant")
    if np.any(series["impact"] != 0):
        ax.plot(t, series["mechanical"] + series["damper"], color="C3", lw=1.4,
                label="sum without impact losses $T+V_s+V_g+E_{damp}$ (as paper's Fig. 5)")
    ax.set_ylabel("Sum\n(J)", fontsize=9)
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    ax.legend(loc="lower left", fontsize=8, frameon=False)
    lo = min(np.min(series["total"]), np.min(series["mechanical"] + series["damper"])) if len(t) else 0
    hi = max(np.max(series["total"]), np.max(series["mechanical"] + series["damper"])) if len(t) else 1
    pad = max(0.15 * (hi - lo), 0.05)
    ax.set_ylim(lo - pad, hi + pad * 2.5)
    for ax in axes:
        for a, b in zip(hs, to, strict=False):
            ax.axvspan(a, b, color="0.9", lw=0, zorder=0)
        for h in hs:
            ax.axvline(h, color="0.35", lw=0.8, ls="--", zorder=1)
        for f in falls:
            ax.axvline(f, color="red", lw=1.2, zorder=1)
        ax.grid(True, axis="y", color="0.92", lw=0.6)
        ax.tick_params(labelsize=8)
    axes[-1].set_xlabel("time (s)")
    if len(t):
        axes[-1].set_xlim(t[0], t[-1])
    handles = [Line2D([], [], color="0.35", lw=0.8, ls="--", label="heel strike"),
               Patch(fc="0.9", label="double stance (heel strike to toe-off)")]
    if falls:
        handles.append(Line2D([], [], color="red", lw=1.2, label="fall"))
    fig.legend(handles=handles, loc="upper right", ncol=len(handles), fontsize=8, frameon=False,
               bbox_to_anchor=(0.97, 0.955))
    drift = float(np.ptp(series["total"])) if len(t) else math.nan
    note = (f"Sum with impact losses varies by {drift:.1e} J over the run. Impact losses: "
            + ("from the bag." if series["impact_source"].startswith(("bag", "GaitEvent")) else
               "recovered from the jumps of the dissipated energy at each heel strike."))
    fig.suptitle("Fig. 5 — energy of the passive walker over time" + (f"\n{title_extra}" if title_extra else ""),
                 fontsize=12)
    fig.text(0.08, 0.01, note, fontsize=8, color="0.2")
    fig.subplots_adjust(left=0.13, right=0.97, top=0.91 if title_extra else 0.93, bottom=0.06, hspace=0.12)
    return fig


def fig6_figure(steps: Mapping[str, Any], title_extra: str = ""):
    """Fig. 6: cumulative COT over steps converging to sin|a|."""
    fig = _new_figure(8.0, 5.2)
    ax = fig.add_subplot(1, 1, 1)
    k = steps["step"]
    s = steps["sin_abs_slope"]
    ax.axhline(s, color="k", ls="--", lw=1.2, label=f"sin|a| = {s:.5f} (eq. 31)")
    ax.plot(k, steps["cot_cumulative"], "o-", color="C0", lw=1.6, ms=5,
            label="cumulative COT: energy lost since the start / ($M_{tot}\\,g\\,\\Delta x$), eq. 30")
    ax.plot(k, steps["cot_step"], "s:", color="C1", lw=1.0, ms=4, label="COT of each step alone")
    ax.set_xlabel("step number")
    ax.set_ylabel("cost of transport (dimensionless)")
    if len(k):
        ax.set_xlim(0.5, k[-1] + 0.5)
        from matplotlib.ticker import MaxNLocator
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        vals = np.concatenate([steps["cot_cumulative"], steps["cot_step"], [s]])
        vals = vals[np.isfinite(vals)]
        span = max(np.ptp(vals), 0.02 * s)
        ax.set_ylim(vals.min() - 0.15 * span, vals.max() + 0.45 * span)
    ax.grid(True, color="0.92")
    ax.legend(loc="upper right", fontsize=8.5, frameon=False)
    ax.set_title("Fig. 6 — cost of transport converging to sin|a|" + (f"\n{title_extra}" if title_extra else ""),
                 fontsize=11)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.86, bottom=0.11)
    return fig


def sim_summary(series: Mapping[str, Any], steps: Mapping[str, Any]) -> dict[str, Any]:
    s = steps["sin_abs_slope"]
    cum = steps["cot_cumulative"]
    losses = [v for v in series["impact_losses"] if math.isfinite(v)]
    return {
        "params_source": SIM_INFO_TOPIC if series["info"].get("params") else "Table I defaults (no sim_info in the bag)",
        "steps": int(len(steps["step"])),
        "duration_s": _num(float(series["t"][-1] - series["t"][0])) if len(series["t"]) else None,
        "status": series["info"].get("status"),
        "sin_abs_slope": s,
        "total_energy_variation_J": _num(float(np.ptp(series["total"]))) if len(series["t"]) else None,
        "impact_source": series["impact_source"],
        "impact_losses_J": [_num(v) for v in series["impact_losses"]],
        "mean_impact_loss_J": _num(float(np.mean(losses))) if losses else None,
        "damper_loss_J": _num(float(series["damper"][-1])) if len(series["t"]) else None,
        "cot_cumulative": [_num(v) for v in cum],
        "cot_step": [_num(v) for v in steps["cot_step"]],
        "cot_final": _num(float(cum[-1])) if len(cum) else None,
        "cot_final_rel_dev": _num(float(cum[-1] / s - 1.0)) if len(cum) else None,
        "cot_step_final_rel_dev": _num(float(steps["cot_step"][-1] / s - 1.0)) if len(cum) else None,
    }


def _write_steps_csv(steps: Mapping[str, Any], series: Mapping[str, Any], path: Path) -> Path:
    hs = [e for e in series["events"] if e["event"] == HEEL_STRIKE]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["step", "t_heel_strike_s", "t_toe_off_s", "step_length_m", "impact_loss_j", "step_loss_j",
                    "lost_since_start_j", "cot_cumulative", "cot_step", "sin_abs_slope"])
        for i in range(len(steps["step"])):
            th = hs[i]["time"] if i < len(hs) else math.nan
            imp = series["impact_losses"][i] if i < len(series["impact_losses"]) else math.nan
            w.writerow([int(steps["step"][i]), _csv_cell(th, "f"), _csv_cell(steps["t_toe_off"][i], "f"),
                        _csv_cell(steps["step_length"][i], "f"), _csv_cell(imp, "f"),
                        _csv_cell(steps["step_lost"][i], "f"), _csv_cell(steps["lost"][i], "f"),
                        _csv_cell(steps["cot_cumulative"][i], "f"), _csv_cell(steps["cot_step"][i], "f"),
                        _csv_cell(steps["sin_abs_slope"], "f")])
    return path


# --------------------------------------------------------------------------------------
# analyze
# --------------------------------------------------------------------------------------


def bag_kind(bag: str | Path) -> str:
    """'sweep' (GaitResults), 'simulate' (walker energy), or 'unknown'."""
    topics = {t["name"] for t in bag_info(bag)["topics"]}
    if GAIT_TOPIC in topics:
        return "sweep"
    if ENERGY_TOPIC in topics:
        return "simulate"
    return "unknown"


def _slope_tag(deg: float) -> str:
    return f"{deg:+.4g}".replace("+", "p").replace("-", "m").replace(".", "_") + "deg"


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def analyze(bag_paths: str | Path | Sequence[str | Path], out_dir: str | Path, velocity: float = 0.6) -> dict[str, Any]:
    """Read the bags, write the figures (PNG) and tables (CSV) into out_dir, return
    {'pngs': [...], 'csv': [...], 'json': path, 'summary': {...}} (summary JSON-ready, also
    written to out_dir/summary.json).

    Sweep bags (all combined into one table): gaits.csv, fig4_<slope>.png per slope, fig7.png.
    Simulate bags: fig5_energy[_<bag>].png, fig6_cot[_<bag>].png, steps[_<bag>].csv."""
    if not (isinstance(velocity, (int, float)) and math.isfinite(velocity) and velocity > 0):
        raise ValueError(f"velocity must be a positive number of m/s, got {velocity!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bags = _paths(bag_paths)
    kinds = {str(b): bag_kind(b) for b in bags}
    pngs: list[str] = []
    csvs: list[str] = []
    summary: dict[str, Any] = {"bags": kinds, "velocity_target_mps": float(velocity)}
    unknown = [b for b, k in kinds.items() if k == "unknown"]
    if unknown:
        summary["ignored"] = unknown
    sweeps = [b for b in bags if kinds[str(b)] == "sweep"]
    sims = [b for b in bags if kinds[str(b)] == "simulate"]
    if not sweeps and not sims:
        raise ValueError("no sweep (GaitResult) or simulate (/walker/energy) data in " + ", ".join(map(str, bags)))
    if sweeps:
        table = gait_table(sweeps)
        csvs.append(str(write_csv(table, out / "gaits.csv")))
        grids = [slope_grid(table, s) for s in slope_values(table)]
        summary["slopes"] = []
        for grid in grids:
            pngs.append(str(_save(fig4_figure(grid, velocity), out / f"fig4_{_slope_tag(grid['slope_deg'])}.png")))
            summary["slopes"].append(sweep_claims(grid))
        fig, contours = fig7_figure(grids, velocity)
        pngs.append(str(_save(fig, out / "fig7.png")))
        summary["fig7"] = _fig7_summary(contours)
        summary["n_gaits"] = len(table["rows"])
    if sims:
        summary["simulations"] = {}
        for b in sims:
            suffix = "" if len(sims) == 1 else f"_{Path(b).name}"
            series = energy_series(b)
            steps = sim_steps(series)
            p = series["info"].get("params", {})
            extra = (f"ra = {p.get('ra', math.nan):.3g} m, rb = {p.get('rb', math.nan):.3g} m, "
                     f"slope a = {math.degrees(p.get('slope', math.nan)):.3g}°, {len(steps['step'])} steps"
                     if p else Path(b).name)
            pngs.append(str(_save(fig5_figure(series, extra), out / f"fig5_energy{suffix}.png")))
            summary["simulations"][str(b)] = sim_summary(series, steps)
            if len(steps["step"]):
                pngs.append(str(_save(fig6_figure(steps, extra), out / f"fig6_cot{suffix}.png")))
                csvs.append(str(_write_steps_csv(steps, series, out / f"steps{suffix}.csv")))
            else:
                summary["simulations"][str(b)]["fig6"] = (
                    f"skipped: no completed step with a hip advance ({SIM_INFO_TOPIC} step_lengths_m and toe-off events)")
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return {"pngs": pngs, "csv": csvs, "json": str(summary_path), "summary": summary}
