"""Figures of scenario runs as PNG files (matplotlib, Agg): the default plot of one run
(:func:`plot_run`) and the paper's figures of Sec. V (:func:`paper_figures`).

Runs are dicts of arrays as made by :func:`emff_system.metrics.from_recording`: ``t`` (s), ``r``
(t, n, 3) m frame I, ``sigma`` (t, n, 3), ``h`` (t, n, 3) N·m·s body frames, ``L`` (t, 3) N·m·s
frame I, ``mu`` (t, n) A·m². Each satellite's curve has its own colour, line style and marker; where
curves coincide within a line width the legend names them. Log axes get only positive values
(zeros, e.g. the error at t = 0 of a run started on target, are left out).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from orbit_plant.attitude import dcm_from_mrp  # noqa: E402

from . import metrics  # noqa: E402
from .scenarios import scenarios  # noqa: E402

AXES = "xyz"
AXIS_COLOURS = ("tab:blue", "tab:orange", "tab:green")
SAT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
               "tab:gray", "tab:olive", "tab:cyan")
SAT_LINES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))
SAT_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*", "<", ">")
MARKS_PER_CURVE = 8
OVERLAP_FRACTION = 0.01   # curves closer than this fraction of the axis height coincide
OVERLAP_TAIL = 0.2        # an overlap from a time on is noted if it lasts this fraction of the samples
DIPOLE_LOG_RATIO = 10.0   # dipoles on a log axis when the peak exceeds the median this many times
LOG_DECADES = 12          # a log axis shows at most this many decades below its largest value,
LOG_PERCENTILE = 2.0      # and no lower than this percentile of its values (not a start's 1e-20)
DPI = 110
SHARE_BOUND = 0.01        # the paper's bound on the wheel-share deviation (maintenance, reconfiguration)


def positive(y: np.ndarray) -> np.ndarray:
    """``y`` with its non-positive (and non-finite) values as NaN, for a log axis."""
    y = np.asarray(y, dtype=float)
    return np.where(np.isfinite(y) & (y > 0.0), y, np.nan)


def time_unit(*runs: dict) -> tuple[float, str]:
    """(seconds per unit, unit) of the time axis of ``runs``: s up to 20 min, h beyond."""
    end = max(float(run["t"][-1]) for run in runs if len(run["t"]))
    return (3600.0, "h") if end > 1200.0 else (1.0, "s")


def sat_style(j: int, n: int, samples: int) -> dict:
    """Line properties of satellite ``j`` (0-based) of ``n``: colour, line style and marker, the
    markers staggered so that coinciding curves still show each one."""
    every = max(1, samples // MARKS_PER_CURVE)
    return {"color": SAT_COLOURS[j % len(SAT_COLOURS)], "ls": SAT_LINES[j % len(SAT_LINES)],
            "marker": SAT_MARKERS[j % len(SAT_MARKERS)], "markevery": (j * every // max(n, 1), every),
            "ms": 4, "lw": 1.3, "fillstyle": "none"}


def satellites(numbers: list[int]) -> str:
    """"sats 2–5" or "sats 1, 3, 4" (1-based numbers)."""
    numbers = sorted(numbers)
    if numbers == list(range(numbers[0], numbers[-1] + 1)) and len(numbers) > 2:
        return f"sats {numbers[0]}–{numbers[-1]}"
    return "sats " + ", ".join(str(k) for k in numbers)


def coinciding(ax, t: np.ndarray, curves: list[np.ndarray]) -> list[tuple[list[int], float]]:
    """Groups (indices into ``curves``, ≥ 2 each) of curves on ``ax`` that lie within
    :data:`OVERLAP_FRACTION` of the axis height of each other (in the axis' scale) from a time on to
    the end, with that time: ``t[0]`` if they coincide throughout. Only overlaps over at least
    :data:`OVERLAP_TAIL` of the samples count."""
    log = ax.get_yscale() == "log"
    lo, hi = ax.get_ylim()
    scale = np.log10 if log else np.asarray
    tolerance = OVERLAP_FRACTION * abs(float(scale(hi) - scale(lo)))
    values = [scale(positive(y)) if log else np.asarray(y, dtype=float) for y in curves]
    parent, start = list(range(len(curves))), {}

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(len(curves)):
        for k in range(i + 1, len(curves)):
            apart = ~(np.abs(values[i] - values[k]) <= tolerance)   # NaN on one side only: apart
            apart &= np.isfinite(values[i]) | np.isfinite(values[k])  # hidden on both: no evidence
            first = int(np.nonzero(apart)[0][-1]) + 1 if apart.any() else 0
            if len(t) - first >= OVERLAP_TAIL * len(t) and len(t) > first:
                a, b = root(i), root(k)
                parent[b] = a
                start[a] = max(start.get(a, 0), start.pop(b, 0), first)
    groups: dict[int, list[int]] = {}
    for i in range(len(curves)):
        groups.setdefault(root(i), []).append(i)
    return [(g, float(t[start.get(r, 0)])) for r, g in groups.items() if len(g) > 1]


def _when(t: float, unit: str) -> str:
    """A time ``t`` in ``unit`` for a note ("25 s", "1.86 h"): in s if under half an hour."""
    if unit == "h" and t < 0.5:
        t, unit = t * 3600.0, "s"
    return f"{t:.0f} {unit}" if t >= 100.0 else f"{t:.3g} {unit}"


def plot_curves(ax, t: np.ndarray, curves: list[np.ndarray], labels: list[str], styles: list[dict], log: bool,
                names: list[str] | None = None, unit: str = "s") -> list[str]:
    """The ``curves`` over ``t`` (in ``unit``), on a log axis if ``log`` (down to the
    :data:`LOG_PERCENTILE` percentile of the values, at most :data:`LOG_DECADES` decades); returns
    the notes for the legend: "sats 2–5 overlap", and on a log axis the curves it cannot show
    ("sat 5 below the axis (at most 5e-10)", "sat 5: zero throughout"); ``names`` name the curves
    in them, default ``labels``."""
    curves = [positive(y) if log else np.asarray(y, dtype=float) for y in curves]
    for y, label, style in zip(curves, labels, styles):
        ax.plot(t, y, label=label, **style)
    if log:
        ax.set_yscale("log")
        drawn = np.concatenate([y[np.isfinite(y)] for y in curves])
        if drawn.size:
            top = drawn.max()
            bottom = max(np.percentile(drawn, LOG_PERCENTILE), top * 10.0 ** -LOG_DECADES)
            ax.set_ylim(bottom / 1.5, top * 1.5)
    names = names or labels
    notes = []
    if log:
        bottom = ax.get_ylim()[0]
        for y, name in zip(curves, names):
            if not np.isfinite(y).any():
                notes.append(f"{name}: zero throughout")
            elif np.nanmax(y) < bottom:
                notes.append(f"{name} below the axis (at most {np.nanmax(y):.2g})")
    for group, since in coinciding(ax, t, curves):
        members = [names[i] for i in group]
        numbers = [int(name.split()[1]) for name in members if name.startswith("sat ")]
        what = satellites(numbers) if len(numbers) == len(members) else ", ".join(members)
        notes.append(f"{what} overlap" + ("" if since == t[0] else f" from t = {_when(since, unit)}"))
    return notes


def plot_satellites(ax, t: np.ndarray, series: np.ndarray, numbers: list[int], log: bool,
                    suffix: str = "", unit: str = "s", **overrides) -> list[str]:
    """One curve per column of ``series`` (t, k) for the satellites ``numbers`` (1-based), styled
    by :func:`sat_style` (and ``overrides``); returns the overlap notes, see :func:`plot_curves`."""
    n = max(numbers)
    names = [f"sat {j}" for j in numbers]
    return [note.replace(" overlap", f"{suffix} overlap") for note in plot_curves(
        ax, t, [series[:, i] for i in range(series.shape[1])], [f"{name}{suffix}" for name in names],
        [{**sat_style(j - 1, n, len(t)), **overrides} for j in numbers], log, names, unit)]


def legend(ax, notes: list[str] = (), **kwargs) -> None:
    """The axis' legend, titled with the overlap ``notes``."""
    ax.legend(fontsize=7, title="\n".join(notes) or None, title_fontsize=7, **kwargs)


def _finish(ax, title: str, ylabel: str, unit: str, name: str) -> None:
    """Title, labels (time in ``unit``) and grid of a panel; ``name`` is its label (``ax.get_label()``)."""
    ax.set(title=title, ylabel=ylabel, xlabel=f"time ({unit})")
    ax.set_label(name)
    ax.grid(alpha=0.3)


def _share_deviation(run: dict, m: int) -> np.ndarray:
    """|h_j − (1/m) C^{B_j/I} L| / max_t |L| per wheel (t, m), NaN when L is zero throughout."""
    peak = np.linalg.norm(run["L"], axis=1).max()
    deviation = np.linalg.norm(metrics.wheel_shares(run, m), axis=2)
    return deviation / peak if peak > 0.0 else np.full_like(deviation, np.nan)


def _wheels_frame_I(run: dict, m: int) -> np.ndarray:
    """C^{I/B_j} h_j of the wheel-carrying satellites (t, m, 3), N·m·s, frame I."""
    C = dcm_from_mrp(run["sigma"][:, :m])
    return np.einsum("tjlk,tjl->tjk", C, run["h"][:, :m])


SHARE_LABEL = r"$|h_j - C^{B_j/I} L/%d|\ /\ \max_t |L|$ (1)"
SPREAD_LABEL = r"$\max_j |h_j - C^{B_j/I} L/%d|\ /\ \max_t |L|$ (1)"


def _position_panel(ax, run, targets, t, unit):
    n = targets.shape[0]
    notes = plot_satellites(ax, t, np.linalg.norm(run["r"] - targets, axis=2), list(range(1, n + 1)), True, unit=unit)
    _finish(ax, "position error, frame I", r"$|r_j - r_{jd}|$ (m)", unit, "position_error")
    legend(ax, notes, ncol=2)


def _attitude_panel(ax, run, t, unit):
    n = run["sigma"].shape[1]
    notes = plot_satellites(ax, t, np.linalg.norm(run["sigma"], axis=2), list(range(1, n + 1)), True, unit=unit)
    _finish(ax, r"attitude: MRP $\sigma_j$ of $B_j$ relative to I", r"$|\sigma_j|$ (1)", unit, "attitude")
    legend(ax, notes, ncol=2)


def _share_panel(ax, run, m, t, unit):
    shares = _share_deviation(run, m) if m else np.zeros((len(t), 0))
    notes = []
    if np.isfinite(shares).any():
        notes = plot_satellites(ax, t, shares, list(range(1, m + 1)), True, unit=unit)
    else:
        ax.text(0.5, 0.5, "no wheels" if m == 0 else "L = 0 throughout", ha="center", transform=ax.transAxes)
    _finish(ax, f"wheel-share deviation ($h_j$ in $B_j$, L in I; 0: each wheel holds L/{m})", SHARE_LABEL % m,
            unit, "wheel_share")
    legend(ax, notes, ncol=2)


def _dipole_panel(ax, run, t, unit):
    n = run["mu"].shape[1]
    mu = positive(run["mu"])
    spiky = np.isfinite(mu).any() and np.nanmax(mu) > DIPOLE_LOG_RATIO * np.nanmedian(mu)
    notes = plot_satellites(ax, t, run["mu"], list(range(1, n + 1)), bool(spiky), unit=unit)
    _finish(ax, r"peak dipole $\max_k \sqrt{\mu_{sin,k}^2 + \mu_{cos,k}^2}$, frame I", r"$\mu_j$ (A·m²)",
            unit, "dipole")
    legend(ax, notes, ncol=2)


def _momentum_panel(ax, run, t, unit):
    ax.plot(t, np.linalg.norm(run["L"], axis=1), color="black", lw=6, alpha=0.2, label="|L|")
    curves = [run["L"][:, k] for k in range(3)]
    labels = [f"$L_{AXES[k]}$" for k in range(3)]
    notes = plot_curves(ax, t, curves, labels, [{"color": AXIS_COLOURS[k], "ls": SAT_LINES[k]} for k in range(3)],
                        False, [f"L_{a}" for a in AXES], unit)
    _finish(ax, "system angular momentum L, frame I", "L (N·m·s)", unit, "momentum")
    legend(ax, notes)


def _figures_text(run, targets, m) -> str:
    """The run's figures of merit (:func:`emff_system.metrics.summary`), one per line."""
    s = metrics.summary(run, targets, m)
    return "\n".join((
        f"largest position-error component  {s['position_error_max']:.3g} m (final {s['position_error_final']:.3g} m)",
        f"largest MRP component             {s['sigma_max']:.3g} (final {s['sigma_final']:.3g})",
        f"largest wheel-share deviation     {100 * s['wheel_spread_max']:.3g} % of max|L| "
        f"(final {100 * s['wheel_spread_final']:.3g} %)",
        f"largest |L|                       {s['max_L']:.3g} N·m·s (final {s['final_L']:.3g} N·m·s)",
        f"peak dipole                       {s['mu_peak']:.4g} A·m²"))


def run_figure(run: dict, targets: np.ndarray, rw_count: int, title: str) -> Figure:
    """The default plot of one run (see :func:`plot_run`); ``targets`` r_d (n, 3) m, frame I."""
    per, unit = time_unit(run)
    t = run["t"] / per
    fig, ax = plt.subplots(3, 2, figsize=(13, 12))
    _position_panel(ax[0, 0], run, targets, t, unit)
    _attitude_panel(ax[0, 1], run, t, unit)
    _share_panel(ax[1, 0], run, rw_count, t, unit)
    _momentum_panel(ax[1, 1], run, t, unit)
    _dipole_panel(ax[2, 0], run, t, unit)
    ax[2, 1].axis("off")
    ax[2, 1].text(0.0, 0.9, "figures of the run\n\n" + _figures_text(run, targets, rw_count),
                  va="top", family="monospace", fontsize=9, transform=ax[2, 1].transAxes)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def plot_run(run: dict, targets: np.ndarray, rw_count: int, title: str, path: Path) -> Path:
    """The default plot of one run, to ``path`` (PNG): position errors |r_j − r_jd| and |σ_j|
    (log), the wheel-share deviation |h_j − (1/m) C^{B_j/I} L| / max_t|L| of the ``rw_count`` = m
    wheel-carrying satellites (log, :func:`emff_system.metrics.wheel_shares`), L in frame I, the
    peak dipoles and the run's figures of merit."""
    return _save(run_figure(run, targets, rw_count, title), path)


def _spread_panel(ax, runs, m):
    """The worst wheel's share deviation of each ``(run, label, line style)`` against the 1 % bound."""
    per, unit = time_unit(*(run for run, _, _ in runs))
    t = max((run["t"] for run, _, _ in runs), key=len) / per
    curves = [np.interp(t, run["t"] / per, metrics.wheel_spread(run, m)) for run, _, _ in runs]
    labels = [label for _, label, _ in runs]
    styles = [{"ls": ls, "color": SAT_COLOURS[i]} for i, (_, _, ls) in enumerate(runs)]
    notes = plot_curves(ax, t, curves, labels, styles, True, unit=unit)
    ax.axhline(SHARE_BOUND, color="gray", lw=0.8, ls=":", label="1 % (the paper's bound)")
    low, high = ax.get_ylim()
    ax.set_ylim(min(low, SHARE_BOUND / 1.5), max(high, SHARE_BOUND * 1.5))
    _finish(ax, "wheel-share deviation, worst wheel", SPREAD_LABEL % m, unit, "wheel_share")
    legend(ax, notes)


def maintenance_figure(proposed: dict, conventional: dict, m: int) -> Figure:
    """Proposed vs conventional law in formation maintenance (like the paper's Fig. 4): the wheel
    momenta in frame I beside L/m per axis (one scale per axis for both laws), L of both laws, and
    the wheel-share deviation."""
    fig = plt.figure(figsize=(16, 12))
    grid = fig.add_gridspec(3, 3)
    laws = (("proposed", proposed, "-"), ("conventional", conventional, "--"))
    per, unit = time_unit(proposed, conventional)
    columns = [fig.add_subplot(grid[1, k]) for k in range(3)]
    for row, (law, run, _) in reversed(list(enumerate(laws))):   # the wider range first: shared scales
        h_I = _wheels_frame_I(run, m)
        for k in range(3):
            ax = columns[k] if row == 1 else fig.add_subplot(grid[0, k], sharey=columns[k])
            ax.plot(run["t"] / per, run["L"][:, k] / m, color="black", lw=6, alpha=0.2, label=f"$L_{AXES[k]}/{m}$")
            notes = plot_satellites(ax, run["t"] / per, h_I[:, :, k], list(range(1, m + 1)), False, unit=unit)
            _finish(ax, f"{law} law: wheel momenta, {AXES[k]} axis",
                    f"$(C^{{I/B_j}} h_j)_{AXES[k]}$ (N·m·s, frame I)", unit, f"{law}_wheels_{AXES[k]}")
            legend(ax, notes, ncol=2)
    ax = fig.add_subplot(grid[2, :2])
    t = max(proposed["t"], conventional["t"], key=len) / per
    curves, labels, styles, names = [], [], [], []
    for law, run, ls in laws:
        for k in range(3):
            curves.append(np.interp(t, run["t"] / per, run["L"][:, k]))
            labels.append(f"$L_{AXES[k]}$ {law}")
            names.append(f"L_{AXES[k]} {law}")
            styles.append({"color": AXIS_COLOURS[k], "ls": ls, "lw": 1.2 if ls == "-" else 2.2,
                           "alpha": 1.0 if ls == "-" else 0.6})
    notes = plot_curves(ax, t, curves, labels, styles, False, names, unit)
    _finish(ax, "system angular momentum L: proposed (solid) vs conventional (dashed)", "L (N·m·s, frame I)",
            unit, "momentum")
    legend(ax, notes, ncol=2)
    _spread_panel(fig.add_subplot(grid[2, 2]), [(run, law, ls) for law, run, ls in laws], m)
    fig.suptitle(f"Formation maintenance: the proposed law keeps each wheel at L/{m}; "
                 "the conventional law's wheels drift apart")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return fig


def reconfiguration_figure(run: dict, targets: np.ndarray, m: int) -> Figure:
    """Reconfiguration: position errors, attitudes, the wheels 1..m converging to L/m (frame I) and
    their share deviation, dipoles, L."""
    per, unit = time_unit(run)
    t = run["t"] / per
    fig, ax = plt.subplots(3, 2, figsize=(13, 12))
    _position_panel(ax[0, 0], run, targets, t, unit)
    _attitude_panel(ax[0, 1], run, t, unit)
    h_I = _wheels_frame_I(run, m)
    for k in range(3):
        ax[1, 0].plot(t, run["L"][:, k] / m, color=AXIS_COLOURS[k], lw=7, alpha=0.25, label=f"$L_{AXES[k]}/{m}$")
        for j in range(m):
            ax[1, 0].plot(t, h_I[:, j, k], color=AXIS_COLOURS[k], ls=SAT_LINES[j % len(SAT_LINES)], lw=1.2,
                          label=f"sat {j + 1}, {AXES[k]}")
    _finish(ax[1, 0], f"wheel momenta of sats 1–{m} (lines) converging to L/{m} (bands)",
            "$C^{I/B_j} h_j$ (N·m·s, frame I)", unit, "wheels")
    low, high = ax[1, 0].get_ylim()
    ax[1, 0].set_ylim(low, high + 0.5 * (high - low))   # room for the legend
    legend(ax[1, 0], ncol=3, loc="upper center")
    _share_panel(ax[1, 1], run, m, t, unit)
    _dipole_panel(ax[2, 0], run, t, unit)
    _momentum_panel(ax[2, 1], run, t, unit)
    fig.suptitle(f"Formation reconfiguration from a random start, wheels on sats 1–{m}")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return fig


def unloading_figure(with_unloading: dict, without: dict, m: int) -> Figure:
    """|L| and the wheel momenta |h_j| with and without the chief's unloading, and the share deviation."""
    fig, ax = plt.subplots(1, 3, figsize=(17, 5.5))
    runs = ((with_unloading, "with unloading", "-"), (without, "without unloading", "--"))
    per, unit = time_unit(with_unloading, without)
    for run, label, ls in runs:
        ax[0].plot(run["t"] / per, np.linalg.norm(run["L"], axis=1), ls=ls, color="black", label=label)
    _finish(ax[0], "|L| of the formation, frame I", "|L| (N·m·s)", unit, "momentum")
    legend(ax[0])
    notes = []
    for run, label, ls in runs:
        notes += plot_satellites(ax[1], run["t"] / per, np.linalg.norm(run["h"][:, :m], axis=2), list(range(1, m + 1)),
                                 False, suffix=f", {label}", unit=unit, ls=ls, marker=None)
    _finish(ax[1], "wheel momenta $|h_j|$ (body frames)", "$|h_j|$ (N·m·s)", unit, "wheels")
    legend(ax[1], notes, ncol=2)
    _spread_panel(ax[2], runs, m)
    fig.suptitle("Momentum accumulation: the chief's magnetorquer unloading bounds |L|")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return fig


def paper_figures(results: dict[tuple[str, str], dict], folder: Path, tag: str) -> list[Path]:
    """The paper-style figures of the runs ``results`` ((system, scenario) → run) into ``folder``
    as ``<figure><tag>.png``: maintenance_momentum_comparison (EmffProposed and EmffConventional
    in maintenance), reconfiguration (EmffProposed), unloading_comparison (EmffUnloading and
    EmffProposed in unloading). A figure whose runs are absent is skipped."""
    cases = scenarios()
    folder = Path(folder)
    made = []
    proposed = results.get(("EmffProposed", "maintenance"))
    conventional = results.get(("EmffConventional", "maintenance"))
    if proposed is not None and conventional is not None:
        made.append(_save(maintenance_figure(proposed, conventional, cases["maintenance"].rw_count),
                          folder / f"maintenance_momentum_comparison{tag}.png"))
    reconfiguration = results.get(("EmffProposed", "reconfiguration"))
    if reconfiguration is not None:
        case = cases["reconfiguration"]
        made.append(_save(reconfiguration_figure(reconfiguration, case.targets, case.rw_count),
                          folder / f"reconfiguration{tag}.png"))
    unloading, accumulating = results.get(("EmffUnloading", "unloading")), results.get(("EmffProposed", "unloading"))
    if unloading is not None and accumulating is not None:
        made.append(_save(unloading_figure(unloading, accumulating, cases["unloading"].rw_count),
                          folder / f"unloading_comparison{tag}.png"))
    return made
