"""A campaign's summary and plots, from its rows (:meth:`~emff_system.campaign.store.Store.table`).

* :func:`summarise`: counts by status, the convergence rate with its 95 % Wilson interval, the
  percentiles of each figure over the samples that ran to the end (status ok), and per grid point
  the convergence rate and the median final position error (of its ok samples);
* :func:`table`: the summary as text; :func:`plot_cdfs` the empirical CDFs of the figures
  (``campaign.png``); :func:`plot_sweep` a 1-D sweep's curves or a 2-D sweep's heatmaps
  (``sweep.png``).
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402

from ..report import UNITS as RUN_UNITS  # noqa: E402
from .spec import Spec  # noqa: E402

PERCENTILES = (5, 50, 95, 100)
# figure → label, unit shown, factor from SI (the rows and summary.json keep SI: m, 1, A·m², s)
SHOWN = {"satellite1_offset": ("satellite 1's reachable target off r_d", "mm", 1e3),
         "position_error_final": ("final position error, largest component", "mm", 1e3),
         "position_error_max": ("max position error, largest component", "mm", 1e3),
         "sigma_final": ("final |sigma|, largest MRP component", "-", 1.0),
         "sigma_max": ("max |sigma|, largest MRP component", "-", 1.0),
         "wheel_spread_final": ("final wheel-share deviation", "% of max |L|", 1e2),
         "wheel_spread_max": ("max wheel-share deviation", "% of max |L|", 1e2),
         "mu_peak": ("peak dipole", "A m^2", 1.0),
         "allocator_failures": ("allocator failures", "steps", 1.0),
         "wall_time": ("wall time per sample", "s", 1.0),
         "setup_time": ("set-up time per sample", "s", 1.0)}
UNITS = {**RUN_UNITS, "satellite1_offset": "m", "setup_time": "s", "elapsed_s": "s", "startup_s": "s",
         "position_error_final_median": "m", "convergence_rate": "1"}
"""summary.json's keys and their SI units."""
CDFS = ("position_error_final", "sigma_final", "wheel_spread_max", "mu_peak")
Z95 = 1.959963984540054


def wilson(successes: int, trials: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a binomial proportion."""
    if trials == 0:
        return (math.nan, math.nan)
    p = successes / trials
    centre = (p + Z95 ** 2 / (2 * trials)) / (1 + Z95 ** 2 / trials)
    half = Z95 * math.sqrt(p * (1 - p) / trials + Z95 ** 2 / (4 * trials ** 2)) / (1 + Z95 ** 2 / trials)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _column(rows: pa.Table, name: str) -> np.ndarray:
    return np.asarray(rows.column(name).to_pylist(), dtype=float)


def summarise(rows: pa.Table, spec: Spec) -> dict:
    """The summary (JSON-ready) of ``rows``; see the module docstring."""
    status = rows.column("status").to_pylist() if rows.num_rows else []
    converged = rows.column("converged").to_pylist() if rows.num_rows else []
    ok = np.array([s == "ok" for s in status], dtype=bool)
    low, high = wilson(sum(converged), len(status))
    out = {"samples": spec.total, "finished": len(status), **{s: status.count(s) for s in ("ok", "diverged", "failed")},
           "converged": int(sum(converged)),
           "convergence_rate": sum(converged) / len(status) if status else math.nan,
           "convergence_rate_95": [low, high],
           "converged_when": {"position_error_final_max_m": spec.converged_position,
                              "sigma_final_max": spec.converged_attitude},
           "percentiles": {}, "grid": []}
    for name in SHOWN:
        if name == "satellite1_offset" and not spec.mass:
            continue   # 0: the targets are reachable with the model's masses
        values = _column(rows, name)[ok] if rows.num_rows else np.zeros(0)
        values = values[np.isfinite(values)]
        if len(values):
            out["percentiles"][name] = {f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}
    errors = sorted({e for e, s in zip(rows.column("error").to_pylist(), status) if s == "failed"}) if status else []
    out["failures"] = errors[:10]
    if spec.grid:
        point = rows.column("point").to_pylist() if rows.num_rows else []
        final = _column(rows, "position_error_final") if rows.num_rows else np.zeros(0)
        for p, values in enumerate(spec.points):
            mine = [i for i, q in enumerate(point) if q == p]
            done = [converged[i] for i in mine]
            finite = final[[i for i in mine if ok[i]]]
            finite = finite[np.isfinite(finite)]
            out["grid"].append({**values, "samples": len(mine), "convergence_rate":
                                sum(done) / len(done) if done else math.nan,
                                "position_error_final_median": float(np.median(finite)) if len(finite) else math.nan})
    return out


def table(summary: dict) -> str:
    """The summary as text: counts, convergence, percentiles with units."""
    low, high = summary["convergence_rate_95"]
    rate = summary["convergence_rate"]
    lines = [f"samples: {summary['finished']} of {summary['samples']} finished: {summary['ok']} ok, "
             f"{summary['diverged']} diverged, {summary['failed']} failed",
             f"converged (final position error <= {1e3 * summary['converged_when']['position_error_final_max_m']:g} mm "
             f"and final |sigma| <= {summary['converged_when']['sigma_final_max']:g}): {summary['converged']} of "
             f"{summary['finished']} = {100 * rate:.1f} % (95 % interval {100 * low:.1f}-{100 * high:.1f} %)",
             "", f"{'over the ok samples':<42}" + "".join(f"{'p' + str(p) if p < 100 else 'max':>11}"
                                                          for p in PERCENTILES) + "  unit"]
    for name, values in summary["percentiles"].items():
        label, unit, factor = SHOWN[name]
        lines.append(f"{label:<42}" + "".join(f"{factor * values[f'p{p}']:>11.4g}" for p in PERCENTILES) + f"  {unit}")
    for error in summary["failures"]:
        lines.append(f"failed: {error}")
    if summary["grid"]:
        names = [k for k in summary["grid"][0] if k not in ("samples", "convergence_rate",
                                                            "position_error_final_median")]
        lines += ["", "".join(f"{n:>24}" for n in names) + f"{'samples':>9}{'converged':>11}{'median final':>14}"]
        for point in summary["grid"]:
            lines.append("".join(f"{point[n]:>24.6g}" for n in names) + f"{point['samples']:>9}"
                         f"{100 * point['convergence_rate']:>10.1f}%{1e3 * point['position_error_final_median']:>11.4g} mm")
    return "\n".join(lines)


def plot_cdfs(rows: pa.Table, spec: Spec, title: str, path: Path) -> Path:
    """Empirical CDFs of the final position error, final |σ|, max wheel-share deviation and peak
    dipole over the samples that ran to the end, the convergence bounds marked."""
    status = np.array(rows.column("status").to_pylist())
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
    bounds = {"position_error_final": spec.converged_position, "sigma_final": spec.converged_attitude}
    for ax, name in zip(axes.flat, CDFS):
        label, unit, factor = SHOWN[name]
        values = np.sort(factor * _column(rows, name)[status == "ok"])
        values = values[np.isfinite(values)]
        if len(values):
            ax.step(values, np.arange(1, len(values) + 1) / len(values), where="post", color="tab:blue")
            if values[0] > 0:
                ax.set_xscale("log")
        if name in bounds:
            ax.axvline(factor * bounds[name], color="tab:red", ls="--", lw=1, label="converged bound")
            ax.legend(loc="lower right")
        ax.set_xlabel(f"{label} ({unit})")
        ax.set_ylabel("fraction of samples")
        ax.set_ylim(0, 1.02)
        ax.grid(True, which="both", alpha=0.3)
    counts = {s: int((status == s).sum()) for s in ("ok", "diverged", "failed")}
    fig.suptitle(f"{title}: {len(status)} samples ({counts['ok']} ok, {counts['diverged']} diverged, "
                 f"{counts['failed']} failed)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_sweep(summary: dict, spec: Spec, title: str, path: Path) -> Path | None:
    """Convergence rate and median final position error against one grid parameter (curves) or
    two (heatmaps); None for other grids."""
    names = sorted(spec.grid)   # the order of spec.points
    if len(names) not in (1, 2):
        return None
    rate = np.array([p["convergence_rate"] for p in summary["grid"]], dtype=float)
    error = 1e3 * np.array([p["position_error_final_median"] for p in summary["grid"]], dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    panels = ((rate * 100, "converged (%)"), (error, "median final position error (mm)"))
    if len(names) == 1:
        x = np.array(spec.grid[names[0]])
        for ax, (values, label) in zip(axes, panels):
            ax.plot(x, values, "o-")
            ax.set_xlabel(names[0])
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    else:
        shape = (len(spec.grid[names[0]]), len(spec.grid[names[1]]))   # points: the first name varies slowest
        for ax, (values, label), limits in zip(axes, panels, ((0.0, 100.0), (None, None))):
            grid = values.reshape(shape)
            image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=limits[0], vmax=limits[1])
            low, high = image.get_clim()
            ax.set_xticks(range(shape[1]), [f"{v:g}" for v in spec.grid[names[1]]])
            ax.set_yticks(range(shape[0]), [f"{v:g}" for v in spec.grid[names[0]]])
            ax.set_xlabel(names[1])
            ax.set_ylabel(names[0])
            for (i, j), value in np.ndenumerate(grid):   # dark text on the bright end of viridis
                bright = high > low and (value - low) / (high - low) > 0.6
                ax.text(j, i, f"{value:.3g}", ha="center", va="center", color="black" if bright else "white",
                        fontsize=8)
            fig.colorbar(image, ax=ax, label=label)
    fig.suptitle(f"{title}: {spec.samples} samples per point")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
