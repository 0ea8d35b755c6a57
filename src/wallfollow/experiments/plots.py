"""The paper's figures as PNGs, drawn from run directories and arrays (matplotlib, Agg backend).

* :func:`plot_trajectories` - greedy trajectories over the map, start and end marked, stalls marked
  (Figs. 2, 4, 5, 6).
* :func:`plot_value_function` - max_a Q(s, a) of all 81 states as a 9 x 9 grid per snapshot, rows
  (R1, R2) and columns (R3, R4), the greedy action written in each cell, unvisited states hatched (Fig. 3);
  with a sonar region 9 x 18, the sonar's near half on the right.
* :func:`plot_learning_curves` - per-episode length and return against episode, stages marked, mean and
  95% band across seeds (``stats.mean_band``: an episode's length never below 0 s).
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError
from wallfollow.experiments.stats import bounds_of, mean_band
from wallfollow.run.evaluate import load_trajectories
from wallfollow.run.evaluations import saved_evaluations
from wallfollow.run.rundir import RunDir, atomic_write_bytes, load_q
from wallfollow.sim.maps import load_map
from wallfollow.task.reward import action_name

CLASS_LETTERS = ("L", "G", "H")  # LOW, GOOD, HIGH
ACTION_LETTERS = ("F", "<", ">", "a", "b", "c", "d", "e", "f")  # forward, left, right, extra actions
MOVING_AVERAGE_EPISODES = 10


def figure(w_in: float, h_in: float) -> Any:
    """A matplotlib Figure of ``w_in`` x ``h_in`` inches on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(w_in, h_in), dpi=100)


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``1 run``, ``3 runs``: a count with its noun in the right number."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def legend_outside(ax: Any, **kwargs: Any) -> Any:
    """The axes' legend to the right of its plotting area, where it hides no data."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, **kwargs)


def save_png(fig: Any, out: Path) -> Path:
    """``fig`` as a PNG at ``out``, written atomically; returns ``out``."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(out, buf.getvalue())
    return out


def plot_trajectories(
    occupied: NDArray[np.bool_],
    bounds_m: tuple[float, float, float, float],
    trajectories: Sequence[tuple[NDArray[np.float64], str]],
    out: Path,
    title: str,
) -> Path:
    """Each trajectory (poses (n, 3), end) as a line over the map: start o, end s, stall X."""
    return save_png(trajectories_figure(occupied, bounds_m, trajectories, title), out)


def trajectories_figure(
    occupied: NDArray[np.bool_],
    bounds_m: tuple[float, float, float, float],
    trajectories: Sequence[tuple[NDArray[np.float64], str]],
    title: str,
) -> Any:
    """:func:`plot_trajectories`'s figure, its legend beside the map."""
    xmin, ymin, xmax, ymax = bounds_m
    sx, sy = xmax - xmin, ymax - ymin
    scale = min(12.0 / sx, 8.0 / sy)
    fig = figure(max(5.0, sx * scale + 1.5) + 2.4, max(4.0, sy * scale + 1.2))
    ax = fig.add_subplot()
    k = max(1, math.ceil(occupied.shape[1] / 1000))  # pool big maps to about screen resolution
    if k > 1:
        ny, nx = occupied.shape[0] // k * k, occupied.shape[1] // k * k
        occupied = np.asarray(occupied[:ny, :nx].reshape(ny // k, k, nx // k, k).any(axis=(1, 3)))
    ax.imshow(occupied, origin="lower", extent=(xmin, xmax, ymin, ymax), cmap="gray_r", vmin=0, vmax=1.6,
              interpolation="nearest")  # fmt: skip
    import matplotlib

    colours = matplotlib.colormaps["tab10"]
    stalls = 0
    for i, (poses, end) in enumerate(trajectories):
        c = colours(i % 10)
        ax.plot(poses[:, 0], poses[:, 1], color=c, lw=1.0, alpha=0.85)
        ax.plot(poses[0, 0], poses[0, 1], "o", color=c, ms=6, mec="black", mew=0.6)
        if end == "stall":
            stalls += 1
            ax.plot(poses[-1, 0], poses[-1, 1], "X", color="red", ms=11, mec="black", mew=0.8)
        else:
            ax.plot(poses[-1, 0], poses[-1, 1], "s", color=c, ms=6, mec="black", mew=0.6)
    from matplotlib.lines import Line2D

    legend = [
        Line2D([], [], marker="o", ls="", color="grey", mec="black", label="start"),
        Line2D([], [], marker="s", ls="", color="grey", mec="black", label="end (time cap / lost wall)"),
        Line2D([], [], marker="X", ls="", color="red", mec="black", ms=10, label=f"stall ({stalls})"),
    ]
    legend_outside(ax, handles=legend)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def state_grid(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-state values (81,) as a 9 x 9 grid: row = R1 + 3 R2, column = R3 + 3 R4 (state = R1 + 3 R2 +
    9 R3 + 27 R4, so the row is ``s % 9`` and the column ``s // 9``); with a sonar region (162,) a 9 x 18
    grid, the columns 9-17 those of the sonar reading near (state + 81)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size % 81:
        raise WallfollowError(f"a value-function grid needs 81 or 162 states, got {v.size}")
    out: NDArray[np.float64] = v.reshape(v.size // 9, 9).T
    return out


def plot_value_function(
    snapshots: Sequence[tuple[int, NDArray[np.float64], NDArray[np.int64] | None]], out: Path, title: str
) -> Path:
    """max_a Q(s, a) per snapshot (episode, Q (81, actions), visits or None), side by side on one colour
    scale; extra actions (``actions.extra_mps``) are lettered a, b, ..."""
    n = len(snapshots)
    n_actions = max(q.shape[1] for _, q, _ in snapshots) if snapshots else 3
    extra = "".join(f", {ACTION_LETTERS[a]} {action_name(a)}" for a in range(3, n_actions))
    halves = snapshots[0][1].shape[0] // 81 if snapshots else 1  # 2 with a sonar region
    fig = figure(3.4 * halves * n + 1.2, 4.2)
    fig.set_layout_engine("constrained")
    vmax = max([float(np.max(np.abs(q))) for _, q, _ in snapshots] + [1e-9])
    labels = [f"{CLASS_LETTERS[i % 3]}{CLASS_LETTERS[i // 3]}" for i in range(9)]  # R1 R2 / R3 R4
    columns = labels + [f"{x}n" for x in labels] if halves == 2 else labels  # n: the sonar reads near
    image = None
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, (episode, q, visits) in zip(axes, snapshots, strict=True):
        v = state_grid(q.max(axis=1))
        unvisited = state_grid(
            (visits.sum(axis=1) == 0) if visits is not None else ~np.any(q != 0.0, axis=1)
        ).astype(bool)
        greedy = state_grid(np.argmax(q, axis=1).astype(np.float64)).astype(int)
        image = ax.imshow(v, cmap="RdBu", vmin=-vmax, vmax=vmax, origin="upper")
        for r in range(9):
            for c in range(v.shape[1]):
                if unvisited[r, c]:
                    ax.add_patch(_hatch(c, r))
                else:
                    colour = "white" if abs(v[r, c]) > 0.6 * vmax else "black"
                    ax.text(c, r, ACTION_LETTERS[greedy[r, c]], ha="center", va="center", fontsize=7,
                            color=colour)  # fmt: skip
        ax.set_xticks(range(v.shape[1]), columns, fontsize=7)
        ax.set_yticks(range(9), labels, fontsize=7)
        sonar = "; ...n: sonar near" if halves == 2 else ""
        ax.set_xlabel(f"R3 R4 (R4 = wall side){sonar}", fontsize=8)
        ax.set_ylabel("R1 R2 (front right, ahead)", fontsize=8)
        ax.set_title(f"episode {episode}: {int((~unvisited).sum())}/{v.size} visited", fontsize=9)
    if image is not None:
        cb = fig.colorbar(image, ax=list(axes), shrink=0.9)
        cb.set_label("max_a Q(s, a)")
    fig.suptitle(
        f"{title}\nL/G/H = LOW/GOOD/HIGH per region; cell letter = greedy action (F forward, < left, "
        f"> right{extra}); hatched = never visited",
        fontsize=9,
    )
    return save_png(fig, out)


def _hatch(c: int, r: int) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((c - 0.5, r - 0.5), 1, 1, facecolor="lightgrey", hatch="xx", edgecolor="grey", lw=0)


def read_episodes(path: Path) -> dict[str, NDArray[Any]]:
    """Columns of ``episodes.csv``: episode, stage, sim_s, return."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return {
        "episode": np.array([int(r["episode"]) for r in rows], dtype=np.int64),
        "stage": np.array([r["stage"] for r in rows]),
        "sim_s": np.array([float(r["sim_s"]) for r in rows]),
        "return": np.array([float(r["return"]) for r in rows]),
    }


def _moving_average(x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    if x.size == 0:
        return x
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.minimum(np.arange(1, x.size + 1), n)
    out: NDArray[np.float64] = (c[1:] - c[np.arange(1, x.size + 1) - k]) / k
    return out


def plot_learning_curves(episode_files: Sequence[Path], out: Path, title: str) -> Path:
    """Episode length [s] and return against episode: mean over runs (10-episode moving average) with
    the 95% band across runs; vertical lines where a stage begins."""
    return save_png(learning_curves_figure(episode_files, title), out)


def learning_curves_figure(episode_files: Sequence[Path], title: str) -> Any:
    """:func:`plot_learning_curves`'s figure: the stages named above the plot, the legends beside it,
    so that no label hides a curve."""
    runs = [read_episodes(p) for p in episode_files]
    n = min(r["episode"].size for r in runs)
    episode = runs[0]["episode"][:n]
    stage = stage_groups(runs[0]["stage"][:n].tolist())
    starts = [0] + [i for i in range(1, n) if stage[i] != stage[i - 1]] if n else []
    fig = figure(10.5, 6.2)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, key, label in ((axes[0], "sim_s", "episode length [s]"), (axes[1], "return", "return")):
        data = np.stack([_moving_average(r[key][:n], MOVING_AVERAGE_EPISODES) for r in runs])
        mean, low, high = mean_band(data, bounds_of(key))  # an episode's length stays >= 0 s
        ax.plot(episode, mean, color="tab:blue", lw=1.2,
                label=f"mean of {counted(len(runs), 'run')}" if len(runs) > 1 else "one run")  # fmt: skip
        if low is not None and high is not None:
            ax.fill_between(episode, low, high, color="tab:blue", alpha=0.25,
                            label="95% band across runs")  # fmt: skip
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        for i in starts[1:]:
            ax.axvline(episode[i] - 0.5, color="black", ls="--", lw=1)
        legend_outside(ax)
    for i in starts:  # above the top axes, clear of the curves
        axes[0].annotate(f"stage: {stage[i]}", (episode[i] - 0.5, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(2, 3), textcoords="offset points", fontsize=8, va="bottom")  # fmt: skip
    axes[1].set_xlabel("episode")
    fig.suptitle(f"{title} ({MOVING_AVERAGE_EPISODES}-episode moving average)", fontsize=10)
    fig.tight_layout()
    return fig


def stage_groups(stages: Sequence[str]) -> list[str]:
    """Each episode's stage name, a run of stages ``NAME-0``, ``NAME-1``, ... (one ``generated:SEEDS``
    stage, expanded into a stage per map) as one ``NAME-0..199``, so that 200 maps are one stage."""
    names = list(dict.fromkeys(stages))
    label = {name: name for name in names}
    i = 0
    while i < len(names):
        m = re.fullmatch(r"(.+)-(\d+)", names[i])
        j = i + 1
        while m and j < len(names) and re.fullmatch(rf"{re.escape(m.group(1))}-\d+", names[j]):
            j += 1
        if j - i > 1 and m:
            group = f"{m.group(1)}-{m.group(2)}..{names[j - 1].rsplit('-', 1)[1]}"
            label.update({name: group for name in names[i:j]})
        i = j
    return [label[s] for s in stages]


def plot_run(run_path: Path, out_dir: Path | None = None) -> list[Path]:
    """Every figure one run directory supports: learning curve, value function at its snapshots, and
    the trajectories of every ``eval/*.npz`` it holds. Returns the files written."""
    run = RunDir(run_path)
    out_dir = out_dir if out_dir is not None else run.path / "figures"
    written = []
    if run.episodes_path.is_file():
        written.append(
            plot_learning_curves([run.episodes_path], out_dir / "learning_curve.png", run.path.name)
        )
    snaps = run.snapshots()
    if snaps:
        chosen = pick_snapshots([e for e, _ in snaps])
        loaded = [(e, *load_q(p)) for e, p in snaps if e in chosen]
        written.append(plot_value_function(loaded, out_dir / "value_function.png", run.path.name))
    for ev in saved_evaluations(run):  # written by `wallfollow evaluate` and `reproduce`
        grid = load_map(ev.world).grid
        title = f"{run.path.name}: greedy after {ev.episode} episodes in {ev.label}"
        written.append(
            plot_trajectories(grid.occupied, grid.bounds_m, load_trajectories(ev.npz_path),
                              out_dir / f"trajectories-{ev.npz_path.stem}.png", title)
        )  # fmt: skip
    return written


def pick_snapshots(episodes: Sequence[int], n: int = 4) -> list[int]:
    """Up to ``n`` snapshot episodes spread over the run, always the last (and 600 when present)."""
    eps = sorted(episodes)
    if len(eps) <= n:
        return eps
    idx = np.unique(np.round(np.linspace(0, len(eps) - 1, n)).astype(int))
    chosen = {eps[i] for i in idx}
    if 600 in eps and 600 not in chosen:
        chosen.discard(eps[idx[-2]])
        chosen.add(600)
    return sorted(chosen)
