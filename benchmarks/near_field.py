"""The near-field coil model against the far-field dipole: relative force error against d/a.

    python benchmarks/near_field.py [--out docs/near-field-error.png]

Three geometries of two satellites with equal coil radii a at distance d, the same dipoles in both
models: coaxial (both dipoles along the line), side by side (both perpendicular to it, parallel) and
the median over 200 random attitudes and dipoles. Prints the table and writes the log-log plot; the
error falls as (a/d)² (slope −2).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from orbit_plant.coils import near_field_force_torque  # noqa: E402
from orbit_plant.electromagnetics import PairGeometry  # noqa: E402

RATIOS = np.geomspace(2.5, 1000.0, 25)


def force_error(r, sigma, a, mu) -> float:
    """|f_near − f_far| / |f_far| on satellite 2."""
    f, _ = near_field_force_torque(r, sigma, np.full(2, a), mu)
    f_far, _ = PairGeometry(r).force_torque(mu, mu)
    return float(np.linalg.norm(f[1] - f_far[1]) / np.linalg.norm(f_far[1]))


def errors(rng) -> dict[str, np.ndarray]:
    """Relative force error per geometry over :data:`RATIOS` (a = 1 m)."""
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    zero = np.zeros((2, 3))
    draws = [(rng.uniform(-0.5, 0.5, (2, 3)), rng.normal(size=(2, 3)), rng.normal(size=3)) for _ in range(200)]
    out = {"coaxial": [], "side by side": [], "random (median)": []}
    for ratio in RATIOS:
        out["coaxial"].append(force_error(ratio * line, zero, 1.0, np.array([[1.0, 0, 0], [1.0, 0, 0]])))
        out["side by side"].append(force_error(ratio * line, zero, 1.0, np.array([[0, 0, 1.0], [0, 0, 1.0]])))
        random = []
        for sigma, mu, direction in draws:
            r = np.array([np.zeros(3), ratio * direction / np.linalg.norm(direction)])
            random.append(force_error(r, sigma, 1.0, mu))
        out["random (median)"].append(np.median(random))
    return {k: np.array(v) for k, v in out.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/near-field-error.png"))
    args = parser.parse_args(argv)
    result = errors(np.random.default_rng(17))
    print("d/a      " + "  ".join(f"{k:>16}" for k in result))
    for i, ratio in enumerate(RATIOS):
        if i % 4 == 0 or i == len(RATIOS) - 1:
            print(f"{ratio:7.1f}  " + "  ".join(f"{v[i]:16.3e}" for v in result.values()))
    for name, values in result.items():
        far = RATIOS >= 10
        slope = np.polyfit(np.log(RATIOS[far]), np.log(values[far]), 1)[0]
        i = int(np.argmin(abs(RATIOS - 10)))
        print(f"{name}: error × (d/a)² {values[i] * RATIOS[i] ** 2:.3g} at d/a = {RATIOS[i]:.3g}, "
              f"{values[-1] * RATIOS[-1] ** 2:.3g} at {RATIOS[-1]:g}; slope over d/a ≥ 10: {slope:.3f}")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, values in result.items():
        ax.loglog(RATIOS, values, marker=".", label=name)
    ax.loglog(RATIOS, 5.0 / RATIOS ** 2, "k:", label="5 (a/d)²")
    ax.set_xlabel("distance / coil radius d/a")
    ax.set_ylabel("|f_near − f_far| / |f_far|")
    ax.set_title("Near-field coils against the far-field dipole model")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
