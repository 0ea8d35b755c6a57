"""The figures are written, non-empty PNGs; ``wallfollow plot RUN`` makes them for one run."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from wallfollow.app.cli import main
from wallfollow.experiments.plots import (
    counted,
    learning_curves_figure,
    plot_learning_curves,
    plot_trajectories,
    plot_value_function,
    stage_groups,
    state_grid,
    trajectories_figure,
)
from wallfollow.run.rundir import RunDir
from wallfollow.sim.maps import load_map

PNG = b"\x89PNG\r\n\x1a\n"


def is_png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 5000 and path.read_bytes()[:8] == PNG


def test_state_grid_puts_r1_r2_in_rows_and_r3_r4_in_columns() -> None:
    grid = state_grid(np.arange(81, dtype=np.float64))
    r1, r2, r3, r4 = 2, 1, 0, 2
    assert grid[r1 + 3 * r2, r3 + 3 * r4] == r1 + 3 * r2 + 9 * r3 + 27 * r4


def test_trajectory_value_and_learning_figures(tmp_path: Path) -> None:
    grid = load_map("small_room").grid
    t = np.linspace(0, 1, 50)
    poses = np.column_stack([-2 + 3 * t, -1.25 + 0 * t, 0 * t])
    out = plot_trajectories(grid.occupied, grid.bounds_m, [(poses, "time"), (poses[:20] + 0.3, "stall")],
                            tmp_path / "traj.png", "two runs")  # fmt: skip
    assert is_png(out)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(81, 3))
    visits = rng.integers(0, 3, size=(81, 3))
    assert is_png(plot_value_function([(50, q, visits), (100, q, None)], tmp_path / "v.png", "Q"))
    run = RunDir(tmp_path / "r")
    rows = [{"stage": "a" if e <= 5 else "b", "episode": e, "start_x_m": 0.0, "start_y_m": 0.0,
             "start_theta_rad": 0.0, "steps": 4, "sim_s": float(e), "return": -float(e), "distance_m": 1.0,
             "end": "stall", "epsilon": 0.1} for e in range(1, 11)]  # fmt: skip
    run.write_episodes(rows)
    files = [run.episodes_path, run.episodes_path]
    assert is_png(plot_learning_curves(files, tmp_path / "lc.png", "curves"))


def test_plot_subcommand_on_a_tiny_run(tmp_path: Path) -> None:
    run = tmp_path / "run"
    sets = ["stages.0.episodes=4", "stages.1.episodes=2", "snapshot_every=2", "stages.1.max_episode_s=20"]
    argv = ["train", "--config", "robust", "--out", str(run), "--quiet"]
    assert main([*argv, *[a for s in sets for a in ("--set", s)]]) == 0
    assert main(["plot", str(run)]) == 0
    assert is_png(run / "figures" / "learning_curve.png")
    assert is_png(run / "figures" / "value_function.png")
    assert main(["plot", str(tmp_path)]) == 2  # not a run directory


def _extent(artist: Any, renderer: Any) -> Any:
    return artist.get_window_extent(renderer)


def _drawn(fig: Any) -> Any:
    """The renderer of ``fig`` drawn on an Agg canvas, so that its artists have their extents."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas: Any = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _episodes(run: RunDir, sim_s: float, n: int = 30, stage_at: int = 21) -> Path:
    rows = [{"stage": "small_room" if e < stage_at else "office", "episode": e, "start_x_m": 0.0,
             "start_y_m": 0.0, "start_theta_rad": 0.0, "steps": 4, "sim_s": sim_s, "return": -float(e),
             "distance_m": 1.0, "end": "stall", "epsilon": 0.1} for e in range(1, n + 1)]  # fmt: skip
    run.write_episodes(rows)
    return run.episodes_path


def test_learning_curve_labels_hide_no_data_and_say_one_run_rightly(tmp_path: Path) -> None:
    """The stage names sit above the plot and the legends beside it: none of them overlaps a plotting
    area. The band (bounded at 0 s) needs two runs; one run is called one run."""
    files = [_episodes(RunDir(tmp_path / f"r{i}"), sim_s) for i, sim_s in enumerate((1.0, 59.0))]
    for runs, label in ((files, "mean of 2 runs"), (files[:1], "one run")):
        fig = learning_curves_figure(runs, "t")
        renderer = _drawn(fig)
        axes = fig.axes
        areas = [_extent(ax.patch, renderer) for ax in axes]
        stages = [t for t in axes[0].texts if t.get_text().startswith("stage: ")]
        assert [t.get_text() for t in stages] == ["stage: small_room", "stage: office"]
        legends = [ax.get_legend() for ax in axes]
        for artist in [*stages, *legends]:
            box = _extent(artist, renderer)
            assert not any(box.overlaps(area) for area in areas), artist
        for a, b in itertools.pairwise(stages):
            assert not _extent(a, renderer).overlaps(_extent(b, renderer))
        texts = [t.get_text() for t in legends[0].get_texts()]
        assert texts[0] == label and ("95% band across runs" in texts) == (len(runs) > 1)
        if len(runs) > 1:  # the episode length's band: 1 s and 59 s give 30 s +- 368 s, clipped at 0 s
            band = axes[0].collections[0].get_paths()[0].vertices
            assert band[:, 1].min() == 0.0


def test_trajectory_legend_is_beside_the_map(tmp_path: Path) -> None:
    grid = load_map("office").grid
    poses = np.column_stack([np.linspace(-9, 9, 40), np.full(40, 6.5), np.zeros(40)])  # along the top
    fig = trajectories_figure(grid.occupied, grid.bounds_m, [(poses, "stall")], "t")
    renderer = _drawn(fig)
    ax = fig.axes[0]
    assert not _extent(ax.get_legend(), renderer).overlaps(_extent(ax.patch, renderer))
    assert "stall (1)" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_counted_says_one_or_many() -> None:
    assert [counted(n, "run") for n in (0, 1, 2)] == ["0 runs", "1 run", "2 runs"]
    assert counted(1, "greedy run") == "1 greedy run" and counted(3, "base") == "3 bases"


def test_the_stages_of_one_generated_range_are_one_stage_in_the_learning_curves() -> None:
    """generated:0-199 expands into stages generated-0 .. generated-199: the curves mark them as one,
    and leave alone stage names that only end in a number."""
    names = ["small_room", "office", *[f"generated-{i}" for i in range(200) for _ in range(5)]]
    groups = stage_groups(names)
    assert groups[:2] == ["small_room", "office"] and set(groups[2:]) == {"generated-0..199"}
    assert stage_groups(["a-1", "b", "a-2"]) == ["a-1", "b", "a-2"]
    assert stage_groups(["office-2", "office-3", "hospital"]) == ["office-2..3", "office-2..3", "hospital"]
