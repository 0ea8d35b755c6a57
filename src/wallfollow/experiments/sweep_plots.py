"""A sweep's comparison plots: per metric and world, each variant's mean over seeds with its 95% interval,
grouped by base config (matplotlib, Agg backend, written atomically)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from wallfollow.experiments.plots import counted, figure, save_png
from wallfollow.experiments.sweepfile import slugify


def plot_metric(
    bases: Sequence[str],
    variants: Sequence[str],
    cells: Mapping[tuple[str, str], Mapping[str, Any]],
    out: Path,
    title: str,
    ylabel: str,
) -> Path:
    """One point per (base, variant) at its mean with the 95% interval as error bars; bases along x,
    variants side by side within a base, one colour each. ``cells`` hold "mean", "low", "high" (None when
    not finite: no point, or no bar for a single seed)."""
    import matplotlib

    n_var = len(variants)
    fig = figure(max(6.0, 3.0 + len(bases) * (0.6 + 0.3 * n_var)), 4.5)
    fig.set_layout_engine("constrained")
    ax = fig.add_subplot()
    colours = matplotlib.colormaps["tab10" if n_var <= 10 else "tab20"]
    width = 0.8
    for j, variant in enumerate(variants):
        xs, ys, below, above = [], [], [], []
        for i, base in enumerate(bases):
            cell = cells.get((base, variant))
            if cell is None or cell.get("mean") is None:
                continue
            mean = float(cell["mean"])
            low, high = cell.get("low"), cell.get("high")
            xs.append(i + (j - (n_var - 1) / 2) * width / max(n_var, 1))
            ys.append(mean)
            below.append(mean - float(low) if low is not None and math.isfinite(low) else 0.0)
            above.append(float(high) - mean if high is not None and math.isfinite(high) else 0.0)
        ax.errorbar(
            xs,
            ys,
            yerr=[below, above],
            fmt="o",
            capsize=4,
            ms=6,
            lw=1.2,
            color=colours(j % colours.N),
            label=variant,
        )
    ax.set_xticks(range(len(bases)), list(bases))
    ax.set_xlim(-0.5, len(bases) - 0.5)
    ax.set_xlabel("base config")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8, title="variant", title_fontsize=8)
    return save_png(fig, out)


def plot_comparison(
    table: Mapping[str, Any], metrics: Sequence[tuple[str, str]], out_dir: Path
) -> list[Path]:
    """``out_dir/METRIC-WORLD.png`` for every (metric, axis label) in ``metrics`` and every world of a
    sweep's aggregate ``table`` (``sweep.aggregate``); returns the files written."""
    bases = list(table["bases"])
    variants = [v["name"] for v in table["variants"]]
    n = len(table["seeds"])
    written = []
    for world in table["worlds"]:
        for metric, label in metrics:
            cells = {}
            for b in bases:
                for v in variants:
                    cell = table["results"][b][v][world].get(metric)
                    if cell is not None:
                        cells[(b, v)] = cell
            title = f"{metric} in {world}: mean and 95% interval over {counted(n, 'seed')}"
            out = Path(out_dir) / f"{metric}-{slugify(world)}.png"
            written.append(plot_metric(bases, variants, cells, out, title, label))
    return written
