"""What a finished table says: class counts, per-motion hold probabilities, figures."""

from __future__ import annotations

import csv
import math
from collections import Counter
from pathlib import Path

#: the grasp map's colours, by class (a class not listed gets grey)
CLASS_COLOURS = {
    "stable": "#2e7d32",
    "saddle": "#f9a825",
    "beyond_fold": "#c62828",
    "no_contact": "#90a4ae",
    "no_squeeze": "#cfd8dc",
    "cap_edge": "#6a1b9a",
    "dn_at_radius": "#1565c0",
    "newton": "#e0e0e0",
    "refused": "#000000",
    "error": "#000000",
}


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple:
    """Wilson score interval of a binomial proportion ``k/n`` (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at
    ``k = 0`` or ``k = n`` (at ``k = n`` the lower end is ``n / (n + z²)``).
    """
    if n <= 0:
        return (0.0, 1.0)
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # the exact ends at k = 0 and k = n (rounding would put them a few ulp inside)
    return (0.0 if k == 0 else max(0.0, mid - half), 1.0 if k == n else min(1.0, mid + half))


def read_table(path) -> list:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def summarise(spec, rows) -> dict:
    """Counts by class (predict) or, per motion, holds out of points with a Wilson interval."""
    out = {"name": spec.name, "compute": spec.compute, "points": len(rows), "keys": list(spec.keys)}
    if spec.compute == "predict":
        out["classes"] = dict(sorted(Counter(r["class"] for r in rows).items()))
        return out
    out["status"] = dict(sorted(Counter(r["status"] for r in rows).items()))
    motions = []
    for j in range(1, spec.n_motions + 1):
        outcomes = Counter(r[f"m{j}_outcome"] for r in rows)
        k, n = outcomes.get("held", 0), len(rows)
        lo, hi = wilson_interval(k, n)
        motions.append(
            {
                "motion": j,
                "held": k,
                "points": n,
                "hold_probability": k / n if n else float("nan"),
                "wilson95": [lo, hi],
                "outcomes": dict(sorted(outcomes.items())),
            }
        )
    out["motions"] = motions
    return out


def plot(spec, rows, out_dir) -> list:
    """The figures of a table (needs matplotlib, the ``plot`` extra); returns their paths.

    predict with a two-axis grid (one sample per point): the class over the two axes;
    simulate: each motion's hold probability with its Wilson 95 % interval.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out_dir = Path(out_dir)
    paths = []
    if spec.compute == "predict" and len(spec.grid_keys) == 2 and spec.n_samples == 1:
        kx, ky = spec.grid_keys
        nx, ny = spec.grid_shape
        classes = sorted({r["class"] for r in rows}, key=lambda c: (c not in CLASS_COLOURS, c))
        code = {c: i for i, c in enumerate(classes)}
        grid = np.full((nx, ny), np.nan)
        for r in rows:
            p = int(r["point"])
            grid[p // ny, p % ny] = code[r["class"]]
        xs = spec.points[::ny, 0]
        ys = spec.points[:ny, 1]
        from matplotlib.colors import ListedColormap

        cmap = ListedColormap([CLASS_COLOURS.get(c, "#bdbdbd") for c in classes])
        fig, ax = plt.subplots(figsize=(7.5, 5))
        ax.pcolormesh(
            xs, ys, grid.T, cmap=cmap, vmin=-0.5, vmax=len(classes) - 0.5, shading="nearest"
        )
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        ax.set_title(f"{spec.name}: predicted class")
        from matplotlib.patches import Patch

        ax.legend(
            handles=[Patch(color=CLASS_COLOURS.get(c, "#bdbdbd"), label=c) for c in classes],
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            fontsize=8,
            borderaxespad=0.0,
        )
        fig.tight_layout()
        p = out_dir / "grasp_map.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    if spec.compute == "simulate":
        s = summarise(spec, rows)
        ms = s["motions"]
        x = [m["motion"] for m in ms]
        pr = np.array([m["hold_probability"] for m in ms])
        lo = np.array([m["wilson95"][0] for m in ms])
        hi = np.array([m["wilson95"][1] for m in ms])
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.bar(x, pr, color="#90caf9")
        ax.errorbar(
            x,
            pr,
            yerr=[np.clip(pr - lo, 0, None), np.clip(hi - pr, 0, None)],
            fmt="none",
            ecolor="k",
            capsize=4,
        )
        ax.set_ylim(0, 1.05)
        ax.set_xlabel("motion")
        ax.set_ylabel("P(hold), Wilson 95 %")
        ax.set_title(f"{spec.name}: {s['points']} points")
        fig.tight_layout()
        p = out_dir / "hold_probability.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    return paths
