"""The figures are written, non-empty PNGs; ``wallfollow plot RUN`` makes them for one run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wallfollow.app.cli import main
from wallfollow.experiments.plots import (
    plot_learning_curves,
    plot_trajectories,
    plot_value_function,
    state_grid,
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
