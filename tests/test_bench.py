"""The benchmark returns every documented figure as a positive finite rate, and the CLI prints it as JSON."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from wallfollow.app.bench import METRICS, format_bench, random_free_poses, run_bench
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.sim.maps import load_map

KEYS = {key for key, _ in METRICS}
LEARNING_KEYS = [f"train_{name}_{unit}" for name in ("paper", "robust") for unit in ("states_per_s", "s")]
LEARNING_KEYS += ["train_paper_vs_fast_near_wall", "train_robust_vs_fast_near_wall"]
LEARNING_KEYS += ["evaluate_states_per_s", "jit_compile_cold_s"]
META_KEYS = {"rounds", "python", "numba", "numpy", "cpu", "time_s"}


def _check(result: dict[str, object], worlds: tuple[str, ...]) -> None:
    assert set(result) == {*worlds, "meta"}
    for name in worlds:
        per = result[name]
        assert isinstance(per, dict)
        assert KEYS <= set(per), KEYS - set(per)
        for key in KEYS:
            value = per[key]
            assert isinstance(value, float) and math.isfinite(value) and value > 0, (name, key, value)
    meta = result["meta"]
    assert isinstance(meta, dict)
    assert META_KEYS <= set(meta)
    assert meta["time_s"] > 0


def test_run_bench_small() -> None:
    worlds = ("small_room", "office")
    result = run_bench(worlds=worlds, rounds=1, n_poses=20, duration_s=0.01, learning=False)
    _check(result, worlds)
    assert result["meta"]["rounds"] == 1
    table = format_bench(result)
    for name in worlds:
        assert name in table
    for key in KEYS:
        assert key in table


def test_random_free_poses_keep_clearance() -> None:
    grid = load_map("office").grid
    poses = random_free_poses(grid, np.random.default_rng(3), 500)
    ix, iy = grid.world_to_cell(poses[:, 0], poses[:, 1])
    assert (grid.clearance_m[iy, ix] >= 0.4).all()
    assert np.all((poses[:, 2] >= -math.pi) & (poses[:, 2] < math.pi))
    again = random_free_poses(grid, np.random.default_rng(3), 500)
    np.testing.assert_array_equal(poses, again)


def test_bench_cli_json() -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "wallfollow.app.cli",
            "bench",
            "--json",
            "--rounds",
            "1",
            "--n-poses",
            "20",
            "--duration-s",
            "0.01",
            "--learners",
            "10",
            "--learning-rounds",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)  # stdout: the JSON alone; the progress is on stderr
    # per world its setup and 7 measurements; 2 protocols and the evaluation: compile, 1 round each; the
    # cold compile; the learners: compile, 1 round
    total = 2 * (1 + 7) + 3 * (1 + 1) + 1 + (1 + 1)
    assert f"bench: {total}/{total} measurements" in proc.stderr
    assert "learning: 10 learners, round 1/1" in proc.stderr
    factor = result.pop("learners10_realtime_factor")
    assert result.pop("learners10_robot_states_per_s") > 0 and factor > 0
    for key in LEARNING_KEYS:
        value = result.pop(key)
        assert isinstance(value, float) and math.isfinite(value) and value > 0, (key, value)
    _check(result, ("office", "hospital"))


def test_learning_bench_reports_learners_realtime_factor() -> None:
    from wallfollow.app.bench_learning import run_learning_bench

    out = run_learning_bench(n_learners=8, rounds=1, episodes=1)
    for key in ("learners8_robot_states_per_s", "learners8_realtime_factor"):
        assert isinstance(out[key], float) and math.isfinite(out[key]) and out[key] > 0
    # simulated seconds per wall second per learner = robot-states/s * 0.25 s / learners
    assert out["learners8_realtime_factor"] == pytest.approx(out["learners8_robot_states_per_s"] * 0.25 / 8)
    result = {"office": {"full_scans_per_s": 1.0}, "learners8_realtime_factor": 12.5, "meta": {}}
    assert "learners8_realtime_factor" in format_bench(result)


def test_protocol_bench_times_each_config_and_the_evaluation() -> None:
    from wallfollow.app.bench_learning import run_protocol_bench

    short = ["stages.0.episodes=3", "stages.1.episodes=1", "stages.1.max_episode_s=10"]
    cfgs = [apply_overrides(load_config(name), short) for name in ("paper", "robust")]
    out = run_protocol_bench(rounds=1, configs=cfgs)
    assert set(out) == {*LEARNING_KEYS[:4], "evaluate_states_per_s"}
    assert all(math.isfinite(v) and v > 0 for v in out.values())


def test_protocol_bench_pairs_each_training_round_with_the_reference_after_it() -> None:
    """The ratio is of figures taken together: the reference is measured once after every training round,
    and with a steady reference the median of the rounds' ratios is the median rate over it."""
    from wallfollow.app.bench_learning import run_protocol_bench

    short = ["stages.0.episodes=2", "stages.1.episodes=0"]
    cfgs = [apply_overrides(load_config("paper"), short)]
    calls: list[str] = []

    def reference() -> float:
        calls.append("ref")
        return 1000.0

    out = run_protocol_bench(rounds=3, configs=cfgs, progress=calls.append, reference=reference)
    # each reference right after its round's training, before that round is reported
    assert [c for c in calls if c == "ref" or "round" in c][:6] == [
        "ref", "protocol paper, round 1/3", "ref", "protocol paper, round 2/3", "ref",
        "protocol paper, round 3/3",
    ]  # fmt: skip
    assert calls.count("ref") == 3
    assert out["train_paper_vs_reference"] == pytest.approx(out["train_paper_states_per_s"] / 1000.0)


def test_cold_compile_is_a_cold_run_less_a_warm_one() -> None:
    """The measurement itself, on a script that compiles nothing but reports its cache directory's use."""
    from wallfollow.app.bench_learning import jit_compile_cold_s

    script = (
        "import json, os, pathlib; d = pathlib.Path(os.environ['NUMBA_CACHE_DIR']); "
        "cold = not (d / 'seen').exists(); (d / 'seen').touch(); print(json.dumps(5.0 if cold else 2.0))"
    )
    assert jit_compile_cold_s(script) == 3.0
