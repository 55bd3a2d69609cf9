"""The paper's figures (Sec. V) from scenario runs, as PNG files (matplotlib, Agg).

Runs are dicts of arrays as made by :func:`emff_system.metrics.from_recording`.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXES = "xyz"
COLOURS = ("tab:blue", "tab:orange", "tab:green")


def _hours(run):
    return run["t"] / 3600.0


def plot_run(run: dict, targets: np.ndarray, title: str, path: Path) -> Path:
    """Positions relative to the targets, MRPs, L and wheel momenta, and peak dipoles of one run."""
    n = run["r"].shape[1]
    fig, ax = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    t = _hours(run)
    for j in range(n):
        ax[0, 0].plot(t, np.maximum(np.linalg.norm(run["r"][:, j] - targets[j], axis=1) * 1e3, 1e-9),
                      label=f"sat {j + 1}")
        ax[0, 1].plot(t, np.maximum(np.linalg.norm(run["sigma"][:, j], axis=1), 1e-12), label=f"sat {j + 1}")
        ax[1, 1].plot(t, run["mu"][:, j], label=f"sat {j + 1}")
    for k in range(3):
        ax[1, 0].plot(t, run["L"][:, k], color=COLOURS[k], lw=2, label=f"L_{AXES[k]} (frame I)")
        for j in range(n):
            ax[1, 0].plot(t, run["h"][:, j, k], color=COLOURS[k], lw=0.8, ls=":")
    ax[0, 0].set(ylabel="|r_j - r_jd| (mm)", yscale="log", title="position error, frame I")
    ax[0, 1].set(ylabel="|sigma_j|", yscale="log", title="attitude (MRP of B_j relative to I)")
    ax[1, 0].set(ylabel="N m s", title="L (thick) and wheel momenta h_j (dotted, body frames)")
    ax[1, 1].set(ylabel="A m^2", title="peak dipole max_k sqrt(mu_sin^2 + mu_cos^2)")
    for a in ax.ravel():
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    for a in ax[1]:
        a.set_xlabel("time (h)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_momentum_comparison(proposed: dict, conventional: dict, path: Path, m: int = 5) -> Path:
    """L and each h_j against time, proposed (solid) vs conventional (dashed): the paper's Fig. 4."""
    fig, ax = plt.subplots(2, 3, figsize=(14, 7), sharex=True)
    panels = [("L (frame I)", lambda r: r["L"])] + [
        (f"h_{j + 1} (body frame B_{j + 1})", lambda r, j=j: r["h"][:, j]) for j in range(m)]
    for a, (label, get) in zip(ax.ravel(), panels):
        for k in range(3):
            a.plot(_hours(proposed), get(proposed)[:, k], color=COLOURS[k], label=f"{AXES[k]} proposed")
            a.plot(_hours(conventional), get(conventional)[:, k], color=COLOURS[k], ls="--", label=f"{AXES[k]} conventional")
        a.set(title=label, ylabel="N m s")
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=7)
    for a in ax[1]:
        a.set_xlabel("time (h)")
    fig.suptitle("Maintenance: angular momentum and wheel momenta, proposed (solid) vs conventional (dashed)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_unloading(with_unloading: dict, without: dict, path: Path) -> Path:
    """|L| and |h_j| against time with and without the chief's unloading (paper Sec. V-C)."""
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.5), sharex=True)
    for run, style, label in ((without, "--", "without unloading"), (with_unloading, "-", "with unloading")):
        ax[0].plot(_hours(run), np.linalg.norm(run["L"], axis=1), ls=style, label=label)
        for j in range(run["h"].shape[1]):
            ax[1].plot(_hours(run), np.linalg.norm(run["h"][:, j], axis=1), ls=style, lw=0.9,
                       label=f"sat {j + 1}, {label}")
    ax[0].set(title="|L| of the formation", ylabel="N m s", xlabel="time (h)")
    ax[1].set(title="|h_j| of every wheel", ylabel="N m s", xlabel="time (h)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
