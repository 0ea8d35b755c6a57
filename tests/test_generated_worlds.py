"""Generated floor plans as worlds: ``generated:SEED`` loads in memory, and a ``generated:SEEDS`` stage
becomes one stage per map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wallfollow.config_io import apply_overrides, from_toml_text, load_config, to_toml
from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import generate
from wallfollow.sim.floorplan_io import write_floorplan
from wallfollow.sim.maps import generated_seed, is_world_file, load_map, resolve_world
from wallfollow.task.task import WallFollowTasks


def test_a_generated_world_is_the_plan_its_world_file_loads(tmp_path: Path) -> None:
    in_memory = load_map("generated:12")
    from_file = load_map(write_floorplan(generate(np.random.default_rng(12)), tmp_path, "gen-12"))
    assert in_memory.name == "generated:12"
    assert np.array_equal(in_memory.grid.occupied, from_file.grid.occupied)
    assert in_memory.grid.origin_m == from_file.grid.origin_m
    assert in_memory.collisions and in_memory.warnings == ()
    assert in_memory.spec.robots[0].pose == from_file.spec.robots[0].pose


@pytest.mark.parametrize("name", ["generated:", "generated:-1", "generated:1.5", "generated:x"])
def test_a_malformed_generated_name_is_refused(name: str) -> None:
    with pytest.raises(WallfollowError, match="generated:SEED"):
        resolve_world(name)


def test_world_names_and_files() -> None:
    assert generated_seed("generated:7") == 7 and generated_seed("office") is None
    assert not is_world_file("office") and not is_world_file("generated:3") and is_world_file("x.world")


def _with_stage(world: str, episodes: int, starts: str = "sampled") -> str:
    return to_toml(load_config("robust")) + (
        f'\n[[stages]]\nname = "gen"\nworld = "{world}"\nepisodes = {episodes}\nepsilon = 0.05\n'
        f'max_episode_s = 120.0\nstarts = "{starts}"\n'
    )


def test_a_generated_stage_becomes_one_stage_per_map() -> None:
    cfg = from_toml_text(_with_stage("generated:3-5", 15, "failure_replay"), "t.toml")
    gen = cfg.stages[2:]
    assert [(s.name, s.world, s.episodes) for s in gen] == [
        ("gen-3", "generated:3", 5), ("gen-4", "generated:4", 5), ("gen-5", "generated:5", 5),
    ]  # fmt: skip
    assert all(s.epsilon == 0.05 and s.max_episode_s == 120.0 and s.starts == "failure_replay" for s in gen)
    assert from_toml_text(to_toml(cfg), "again.toml") == cfg  # expanded once, stable
    assert apply_overrides(cfg, ["stages.2.episodes=7"]).stages[2].episodes == 7


@pytest.mark.parametrize(
    ("world", "episodes", "message"),
    [
        ("generated:0-3", 10, "do not split evenly over 4"),
        ("generated:999999-1000000", 2, "test set"),
        ("generated:a-b", 2, "generated:SEEDS"),
    ],
)
def test_a_bad_generated_stage_names_its_key(world: str, episodes: int, message: str) -> None:
    with pytest.raises(WallfollowError, match=message) as info:
        from_toml_text(_with_stage(world, episodes), "t.toml")
    assert "stages" in str(info.value.where)


def test_a_task_runs_on_a_generated_world() -> None:
    cfg = load_config("robust")
    tasks = WallFollowTasks(cfg, "generated:4", 30.0, 2)
    rngs = [np.random.default_rng(0), np.random.default_rng(1)]
    idx = np.arange(2, dtype=np.int64)
    tasks.reset(idx, rngs)
    out = tasks.step(idx, np.zeros(2, dtype=np.int64), rngs)
    assert out.states.shape == (2,)
