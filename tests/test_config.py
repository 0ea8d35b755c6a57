"""Configs: the built-in files, TOML round trip, overrides, and errors that name the key to fix."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import pytest

from wallfollow.config import AgentConfig, Config, EncoderConfig, StageConfig
from wallfollow.config_io import (
    apply_overrides,
    builtin_config_path,
    from_toml_text,
    load_config,
    to_dict,
    to_toml,
)
from wallfollow.errors import WallfollowError


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted keys of a nested dict (list items by index), e.g. ``stages.1.world``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, f"{key}."))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, item in enumerate(v):
                out.update(_flat(item, f"{key}.{i}."))
        else:
            out[key] = v
    return out


def test_paper_toml_is_the_defaults() -> None:
    """configs/paper.toml spells out Config() exactly: the code's defaults are the paper."""
    assert load_config("paper") == Config()


def test_paper_values() -> None:
    """Table I (γ = 0.1, λ = 0.9, α = 0.1) and section II.F: 600 small-room episodes, then 48 greedy ones."""
    cfg = load_config("paper")
    assert (cfg.agent.gamma, cfg.agent.lam, cfg.agent.alpha) == (0.1, 0.9, 0.1)
    assert cfg.agent.epsilon_decay == 0.999
    assert cfg.snapshot_every == 50
    assert [(st.world, st.episodes) for st in cfg.stages] == [("small_room", 600), ("office", 48)]
    assert cfg.stages[1].epsilon == 0.0
    assert cfg.stages[0].epsilon > 0.0
    assert cfg.encoder.region_bounds_deg == (-45.0, -15.0, 15.0, 75.0, 135.0)
    assert (cfg.encoder.distance_m, cfg.encoder.tolerance_m, cfg.encoder.reward_region) == (0.75, 0.25, 4)
    assert cfg.state_s == pytest.approx(0.25)


def _keys_marked_changed(toml_text: str) -> set[str]:
    """Dotted keys of the lines whose comment says CHANGED, following [table] and [[stages]] headers."""
    keys: set[str] = set()
    table = ""
    stage_index = -1
    for line in toml_text.splitlines():
        code = line.split("#", 1)[0].strip()
        if code.startswith("[["):
            stage_index += 1
            table = f"{code.strip('[]').strip()}.{stage_index}."
        elif code.startswith("["):
            table = f"{code.strip('[]').strip()}."
        elif "=" in code and "CHANGED" in line:
            keys.add(table + code.split("=", 1)[0].strip())
    return keys


def test_robust_differs_from_paper_only_where_marked() -> None:
    """robust.toml changes exactly the keys its comments mark CHANGED (and its name), nothing else."""
    paper, robust = _flat(to_dict(load_config("paper"))), _flat(to_dict(load_config("robust")))
    assert paper.keys() == robust.keys()
    differing = {k for k in paper if paper[k] != robust[k]}
    marked = _keys_marked_changed(builtin_config_path("robust").read_text(encoding="utf-8"))
    assert marked, "robust.toml marks no key CHANGED"
    assert differing == marked | {"name"}
    assert robust["name"] == "robust"


def test_generalist_differs_from_robust_only_where_marked() -> None:
    """generalist.toml changes exactly the keys marked CHANGED and adds one stage marked ADDED: 2000
    episodes on generated buildings 0-399, which validation expands into 400 stages of 5, all trained on
    maps disjoint from the test set; every change names the measurements (M1, M2, ...) the header gives."""
    robust, generalist = load_config("robust"), load_config("generalist")
    assert generalist.stages[:2] == robust.stages
    added = generalist.stages[2:]
    assert [s.world for s in added] == [f"generated:{i}" for i in range(400)]
    stages = {(s.episodes, s.epsilon, s.starts, s.replay_probes, s.replay_probe_s) for s in added}
    assert stages == {(5, 0.1, "failure_replay", 5, 300.0)}
    head = dataclasses.replace(generalist, stages=robust.stages)
    a, b = _flat(to_dict(robust, keep_none=True)), _flat(to_dict(head, keep_none=True))
    assert a.keys() == b.keys()
    differing = {k for k in a if a[k] != b[k]}
    text = builtin_config_path("generalist").read_text(encoding="utf-8")
    assert differing == _keys_marked_changed(text) | {"name"}
    shipped = {"agent.gamma", "policy_snapshots", "reward.variant", "encoder.sonar", "encoder.sonar_clear_m"}
    assert shipped <= differing
    assert text.count("# ADDED") == 1 and "[[stages]]                     # ADDED" in text
    marked = [line for line in text.splitlines() if "# CHANGED" in line or "# ADDED" in line]
    labels = [re.search(r"\((M\d(?:, M\d)*)\)", line) for line in marked]
    assert len(marked) == 7 and all(labels)
    named = {m for found in labels if found for m in found.group(1).split(", ")}
    assert named == {f"M{i}" for i in range(1, 7)}
    assert all(re.search(rf"^# {m} ", text, re.MULTILINE) for m in named)


@pytest.mark.parametrize(
    "cfg",
    [
        Config(),
        load_config("robust"),
        load_config("generalist"),
        Config(
            name="custom",
            seed=12,
            encoder=EncoderConfig(region_bounds_deg=(-45.0, -15.0, 15.0, 45.0, 75.0, 135.0), reward_region=5),
            agent=AgentConfig(alpha=0.05, trace="accumulating"),
            stages=(StageConfig("h", "hospital", 3, 0.25, 7.5),),
        ),
    ],
    ids=["paper", "robust", "generalist", "custom"],
)
def test_toml_round_trip(cfg: Config) -> None:
    """to_toml then from_toml_text gives an equal Config (every field, tuples included)."""
    text = to_toml(cfg)
    assert from_toml_text(text, "round-trip") == cfg
    assert to_toml(from_toml_text(text, "round-trip")) == text


def test_partial_file_fills_defaults(tmp_path: Path) -> None:
    """A file naming one key gets every other value from the defaults."""
    path = tmp_path / "mine.toml"
    path.write_text("[agent]\ngamma = 0.5\n", encoding="utf-8")
    assert load_config(path) == dataclasses.replace(Config(), agent=AgentConfig(gamma=0.5))
    assert load_config(str(path)) == load_config(path)


def test_apply_overrides_nested_and_list_items() -> None:
    """Dotted keys reach nested tables and list items; values parse as TOML, bare words as strings."""
    base = Config()
    cfg = apply_overrides(
        base,
        [
            "agent.gamma=0.9",
            "stages.1.world=hospital",
            "stages.0.episodes=7",
            "reward.variant=no_turn_reward",
            'agent.trace="accumulating"',
            "encoder.region_bounds_deg=[-45, -15, 15, 45, 75, 135]",
            "seed = 3",
            "stage4_obstacle_return=true",
        ],
    )
    assert cfg.agent.gamma == 0.9
    assert cfg.stages[1].world == "hospital"
    assert cfg.stages[1].name == "office"  # only the key named changes
    assert cfg.stages[0].episodes == 7
    assert cfg.reward.variant == "no_turn_reward"
    assert cfg.agent.trace == "accumulating"
    assert cfg.encoder.region_bounds_deg == (-45.0, -15.0, 15.0, 45.0, 75.0, 135.0)
    assert cfg.seed == 3
    assert cfg.stage4_obstacle_return is True
    assert base == Config()  # the input is not modified
    assert apply_overrides(base, []) == base
    assert isinstance(apply_overrides(base, ["agent.alpha=1"]).agent.alpha, float)


def _error(overrides: list[str]) -> WallfollowError:
    with pytest.raises(WallfollowError) as info:
        apply_overrides(Config(), overrides)
    return info.value


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("nope=1", "nope"),
        ("agent.gamm=0.1", "agent.gamm"),
        ("agent.gamma.x=1", "agent.gamma.x"),
        ("nope.alpha=1", "nope"),
        ("stages.5.episodes=1", "stages.5"),
        ("stages.x.episodes=1", "stages.x"),
        ("stages.0.nope=1", "stages.0.nope"),
        ('agent.alpha="x"', "agent.alpha"),
        ("agent.alpha=x", "agent.alpha"),
        ("stages.0.episodes=1.5", "stages.0.episodes"),
        ("laser.beams=true", "laser.beams"),
        ("laser.beams=2.0", "laser.beams"),
        ("stage4_obstacle_return=1", "stage4_obstacle_return"),
        ("agent.trace=3", "agent.trace"),
        ("agent=1", "agent"),
        ("encoder.region_bounds_deg=1", "encoder.region_bounds_deg"),
        ('encoder.region_bounds_deg=["a", "b"]', "encoder.region_bounds_deg.0"),
        ("agent.alpha=nan", "agent.alpha"),
        ("agent.alpha=inf", "agent.alpha"),
        ("agent.alpha=0", "agent.alpha"),
        ("agent.alpha=-0.1", "agent.alpha"),
        ("agent.lam=-0.01", "agent.lam"),
        ("agent.lam=1.5", "agent.lam"),
        ("agent.gamma=-0.1", "agent.gamma"),
        ("agent.gamma=1.01", "agent.gamma"),
        ("stages.0.epsilon=-0.1", "stages.0.epsilon"),
        ("stages.1.epsilon=1.5", "stages.1.epsilon"),
        ("stages.0.episodes=-1", "stages.0.episodes"),
        ("stages.0.max_episode_s=0", "stages.0.max_episode_s"),
        ("agent.trace=eligibility", "agent.trace"),
        ("reward.variant=other", "reward.variant"),
        ("encoder.reward_region=5", "encoder.reward_region"),
        ("encoder.region_bounds_deg=[0, 0]", "encoder.region_bounds_deg"),
        ("encoder.tolerance_m=0.75", "encoder.tolerance_m"),
        ("snapshot_every=0", "snapshot_every"),
        ("policy_snapshots=0", "policy_snapshots"),
        ("stages.1.world=generated:x", "stages.1.world"),
        ("stages.1.world=generated:0-4", "stages.1.episodes"),
        ("seed=-1", "seed"),
        ("stages.0.world=nope", "stages.0.world"),
        ("stages.1.world=missing.world", "stages.1.world"),
    ],
)
def test_bad_override_names_the_key(override: str, key: str) -> None:
    """Unknown keys, wrong types and out-of-range values raise WallfollowError whose ``where`` is the key."""
    err = _error([override])
    assert err.where == key, str(err)
    assert str(err).startswith(f"{key}: ")
    assert "\n" not in str(err)


def test_override_without_equals() -> None:
    """An override that is not key=value says so."""
    err = _error(["agent.gamma"])
    assert "key=value" in err.message


def test_validation_accepts_boundary_values() -> None:
    """The closed ends of the ranges are allowed: α = 1, λ, γ, ε in {0, 1}, 0 episodes."""
    cfg = apply_overrides(
        Config(),
        ["agent.alpha=1", "agent.lam=0", "agent.gamma=1", "stages.0.epsilon=1", "stages.1.episodes=0"],
    )
    assert (cfg.agent.alpha, cfg.agent.lam, cfg.agent.gamma) == (1.0, 0.0, 1.0)
    cfg = apply_overrides(Config(), ["agent.lam=1", "agent.gamma=0", "stages.0.epsilon=0"])
    assert (cfg.agent.lam, cfg.agent.gamma, cfg.stages[0].epsilon) == (1.0, 0.0, 0.0)


def test_malformed_toml_names_the_file(tmp_path: Path) -> None:
    """A file that is not TOML gives an error naming the file."""
    path = tmp_path / "broken.toml"
    path.write_text("[agent\ngamma = 0.1\n", encoding="utf-8")
    with pytest.raises(WallfollowError) as info:
        load_config(path)
    assert info.value.where == str(path)
    assert "TOML" in info.value.message


def test_bad_value_in_file_names_file_and_key(tmp_path: Path) -> None:
    """A wrong value inside a file names both the file and the key."""
    path = tmp_path / "bad.toml"
    path.write_text('[agent]\nalpha = "fast"\n', encoding="utf-8")
    with pytest.raises(WallfollowError) as info:
        load_config(path)
    assert info.value.where == f"{path}: agent.alpha"
    path.write_text("[[stages]]\nworld = 'small_room'\nepisodes = -3\n", encoding="utf-8")
    with pytest.raises(WallfollowError) as info:
        load_config(path)
    assert info.value.where == f"{path}: stages.0.episodes"
    path.write_text("[agent]\ngamm = 0.1\n", encoding="utf-8")
    with pytest.raises(WallfollowError) as info:
        load_config(path)
    assert info.value.where == f"{path}: agent.gamm"


def test_missing_config_file(tmp_path: Path) -> None:
    """Neither a built-in nor a file: the error names what was asked for."""
    with pytest.raises(WallfollowError) as info:
        load_config(tmp_path / "nope.toml")
    assert info.value.where == str(tmp_path / "nope.toml")
    with pytest.raises(WallfollowError):
        load_config("papr")


def test_relative_world_path_is_relative_to_the_config_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``world = "../worlds/room.world"`` in configs/mine.toml means tmp/worlds/room.world, from any cwd."""
    (tmp_path / "worlds").mkdir()
    world = tmp_path / "worlds" / "room.world"
    world.write_text("# a world file\n", encoding="utf-8")
    (tmp_path / "configs").mkdir()
    path = tmp_path / "configs" / "mine.toml"
    path.write_text(
        '[[stages]]\nname = "room"\nworld = "../worlds/room.world"\n'
        '[[stages]]\nname = "office"\nworld = "office"\n',
        encoding="utf-8",
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_config(path)
    assert Path(cfg.stages[0].world) == world.resolve()
    assert cfg.stages[1].world == "office"  # built-in names are left alone
    # and the resolved config reloads to the same thing from yet another folder
    again = tmp_path / "elsewhere" / "resolved.toml"
    again.write_text(to_toml(cfg), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    assert load_config(again) == cfg


def test_relative_world_path_not_relative_to_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A world next to the cwd but not next to the config file is not found, and the key is named."""
    (tmp_path / "room.world").write_text("# a world file\n", encoding="utf-8")
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "mine.toml"
    path.write_text('[[stages]]\nworld = "room.world"\n', encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(WallfollowError) as info:
        load_config(path)
    assert info.value.where is not None
    assert re.fullmatch(rf"{re.escape(str(path))}: stages\.0\.world", info.value.where)
