"""``wallfollow sweep`` on tiny budgets: the same table from the process pool (any --jobs) and from Ray,
done seeds skipped, a changed sweep file refused, bad sweep files as one-line errors, grids expanded."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest

import wallfollow.run.train
from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.config import StageConfig
from wallfollow.config_io import load_config
from wallfollow.errors import WallfollowError
from wallfollow.experiments.sweep import aggregate, run_sweep, run_sweeps
from wallfollow.experiments.sweepfile import load_sweep, seed_ranges, slugify
from wallfollow.experiments.testset import world_paths

TINY = [
    "stages.0.episodes=10",
    "stages.1.episodes=2",
    "stages.0.max_episode_s=20",
    "stages.1.max_episode_s=20",
]
HEADER = """name = "tiny"
description = "Does a larger step size help on a tiny budget?"
bases = ["paper", "robust"]
seeds = "0-1"
worlds = ["small_room"]
starts = 2
cap_s = 10.0
"""


def variant(name: str, *sets: str) -> str:
    items = ", ".join(f'"{s}"' for s in (*TINY, *sets))
    return f'\n[[variants]]\nname = "{name}"\nset = [{items}]\n'


TWO_VARIANTS = HEADER + variant("α 0.1 (paper)") + variant("α 0.5", "agent.alpha=0.5")


def write(folder: Path, text: str, name: str = "tiny.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def outputs(out: Path) -> tuple[bytes, bytes]:
    return (out / "sweep.md").read_bytes(), (out / "sweep.json").read_bytes()


def count_training(monkeypatch: pytest.MonkeyPatch) -> list[list[int]]:
    """The seeds of every lockstep training the trials start from now on, one list per call."""
    trained: list[list[int]] = []
    real = wallfollow.run.train.train_many

    def counting(cfgs: Any, *args: Any, **kwargs: Any) -> Any:
        trained.append([c.seed for c in cfgs])
        return real(cfgs, *args, **kwargs)

    monkeypatch.setattr("wallfollow.experiments.trial.train_many", counting)
    return trained


@pytest.fixture(scope="module")
def pooled(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(sweep file, output) of 2 bases x 2 variants x 2 seeds run on a pool of 2 processes."""
    folder = tmp_path_factory.mktemp("sweep")
    path = write(folder, TWO_VARIANTS)
    result = run_sweep(load_sweep(path), folder / "jobs2", jobs=2, show_progress=False)
    assert (result.trained, result.skipped) == (8, 0)
    return path, folder / "jobs2"


def test_the_pool_writes_one_table_whatever_the_jobs(
    pooled: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, out = pooled
    assert main(["sweep", str(path), "--out", str(tmp_path / "jobs1"), "--jobs", "1", "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'jobs1' / 'sweep.md'}"
    assert outputs(tmp_path / "jobs1") == outputs(out)
    md = (out / "sweep.md").read_text(encoding="utf-8")
    assert md.startswith("# Sweep `tiny`\n\nDoes a larger step size help on a tiny budget?\n")
    assert "| base | variant | n | time_in_band | cap share | stalls_per_100m | mean_survival_s |" in md
    for base in ("paper", "robust"):
        for name in ("α 0.1 (paper)", "α 0.5"):
            assert f"| {base} | {name} | 2 | " in md
    for metric in ("time_in_band", "cap_share", "mean_survival_s", "clean_follower", "zero_q_share"):
        assert (out / "figures" / f"{metric}-small_room.png").stat().st_size > 5000
    run = out / "robust" / "alpha-0.5" / "seed-1"
    for name in ("config.toml", "episodes.csv", "result.json", "q/00012.npz"):
        assert (run / name).is_file()
    result = run_sweep(load_sweep(path), out, show_progress=False, report=False)
    values = result.values("robust", "α 0.5", "small_room", "time_in_band")
    assert sorted(values) == [0, 1] and all(0.0 <= v <= 1.0 for v in values.values())
    iv = result.interval("robust", "α 0.5", "small_room", "time_in_band")
    assert iv.n == 2 and iv.low <= iv.mean <= iv.high
    assert result.variant_names == ["α 0.1 (paper)", "α 0.5"]


def test_ray_gives_the_same_table(
    pooled: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    ray = pytest.importorskip("ray")
    path, out = pooled
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    try:
        result = run_sweep(load_sweep(path), tmp_path / "ray", backend="ray", jobs=2, show_progress=False)
    finally:
        ray.shutdown()
    assert result.trained == 8
    assert outputs(tmp_path / "ray") == outputs(out)


def test_done_seeds_are_not_run_again(pooled: tuple[Path, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    path, out = pooled
    before = outputs(out)
    mtimes = {p: p.stat().st_mtime_ns for p in out.glob("*/*/seed-*/**/*")}
    trained = count_training(monkeypatch)
    result = run_sweep(load_sweep(path), out, jobs=1, show_progress=False)
    assert (result.trained, result.skipped, trained) == (0, 8, [])
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    assert outputs(out) == before
    (out / "paper" / "alpha-0.5" / "seed-1" / "result.json").unlink()  # one seed lost: only it is rerun
    result = run_sweep(load_sweep(path), out, jobs=1, show_progress=False)
    assert (result.trained, result.skipped, trained) == (1, 7, [[1]])
    assert outputs(out) == before  # trained alone, byte-identical to trained in lockstep


def test_a_changed_sweep_file_is_refused_unless_forced(
    pooled: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, out = pooled
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    changed = write(tmp_path, HEADER + variant("α 0.1 (paper)") + variant("α 0.5", "agent.alpha=0.6"))
    assert main(["sweep", str(changed), "--out", str(copy), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert_one_line_error(2, err, "result.json")
    assert "--force" in err and "sweep file" in err
    result = run_sweep(load_sweep(changed), copy, jobs=2, show_progress=False, force=True)
    assert (result.trained, result.skipped) == (4, 4)  # only the changed variant, for both bases
    assert outputs(copy) != outputs(out)


BAD = [
    (HEADER.replace("seeds =", "sedes =") + variant("a"), "bad.toml: sedes: unknown key"),
    (HEADER + variant("a").replace("set =", "sett ="), "bad.toml: variants.0.sett: unknown key"),
    (HEADER + variant("a") + variant("a"), "bad.toml: variants.1.name"),
    (HEADER + variant("a") + variant("b", "agent.gama=0.9"), "bad.toml: variants.1.set: agent.gama: unknown"),
    (HEADER + variant("a", "agent.gamma=2"), "bad.toml: variants.0.set: agent.gamma: must be in [0, 1]"),
    (HEADER + variant("a", "seed=3"), "bad.toml: variants.0.set.4"),
    (HEADER + "\nvariants = []\n", "bad.toml: variants"),
    (HEADER, "bad.toml: variants"),
    (HEADER.replace('seeds = "0-1"', 'seeds = "0-x"') + variant("a"), "bad.toml: seeds"),
    (HEADER.replace('seeds = "0-1"', "seeds = [0, 1]") + variant("a"), "bad.toml: seeds: must be"),
    (HEADER.replace("starts = 2", 'starts = "2"') + variant("a"), "bad.toml: starts: must be"),
    (HEADER.replace("cap_s = 10.0", "cap_s = -1.0") + variant("a"), "bad.toml: cap_s"),
    (HEADER.replace('name = "tiny"', 'name = "a/b"') + variant("a"), "bad.toml: name"),
    (HEADER.replace('name = "tiny"\n', "") + variant("a"), "bad.toml: name: missing"),
    (HEADER.replace('"small_room"]', '"nowhere"]') + variant("a"), "bad.toml: worlds.0"),
    (HEADER.replace('"small_room"]', '"small_room", "maps/*.world"]') + variant("a"),
     "bad.toml: worlds.1: 'maps/*.world' matches no file"),
    (HEADER.replace('"small_room"]', '"small_room", "test-set", "test-set"]') + variant("a"),
     "bad.toml: worlds.2: 'test-set': a world named 'gen-1000000' is already listed"),
    (HEADER.replace('"robust"]', '"robust", "nope.toml"]') + variant("a"), "bad.toml: bases.2"),
    (HEADER + variant("a") + '[[variants.append_stages]]\nepsilon = 2.0\n',
     "bad.toml: variants.0.append_stages.0.epsilon: must be in [0, 1]"),
    (HEADER + variant("a") + '[[variants.append_stages]]\nepsiloon = 0.1\n',
     "bad.toml: variants.0.append_stages.0.epsiloon: unknown key"),
    (HEADER + variant("a") + '[grid]\n"agent.gama" = [0.1]\n', "bad.toml: grid: agent.gama: unknown key"),
    (HEADER + variant("a") + '[grid]\n"agent.gamma" = []\n', "bad.toml: grid.agent.gamma"),
    (HEADER + "[[variants]\n", "bad.toml: not valid TOML"),
]  # fmt: skip


def test_worlds_name_the_test_set_and_globs(tmp_path: Path) -> None:
    """``test-set`` is the ten shipped test buildings in seed order; a glob is every matching world file,
    sorted, relative to the sweep file; built-in names stay names."""
    maps = tmp_path / "maps"
    maps.mkdir()
    shutil.copy(world_paths()[0].with_suffix(".png"), maps)  # the bitmap both worlds name
    for name in ("b", "a"):
        shutil.copy(world_paths()[0], maps / f"{name}.world")
    text = HEADER.replace('"small_room"]', '"small_room", "test-set", "maps/*.world"]') + variant("a")
    sweep = load_sweep(write(tmp_path, text))
    labels = [label for label, _ in sweep.worlds]
    assert labels == ["small_room", *(p.stem for p in world_paths()), "a", "b"]
    assert dict(sweep.worlds)["small_room"] == "small_room"
    assert dict(sweep.worlds)["gen-1000003"] == str(world_paths()[3])
    assert dict(sweep.worlds)["a"] == str((maps / "a.world").resolve())


def test_appended_stages_may_train_in_generated_buildings(tmp_path: Path) -> None:
    """A ``generated:`` world in ``append_stages`` names the generator's buildings, not a path beside the
    sweep file: one stage per building."""
    text = (
        HEADER
        + variant("a")
        + '[[variants.append_stages]]\nname = "g"\nworld = "generated:3-4"\nepisodes = 2\n'
    )
    [cfg] = [c for (base, _), c in load_sweep(write(tmp_path, text)).configs.items() if base == "paper"]
    assert [st.world for st in cfg.stages[2:]] == ["generated:3", "generated:4"]


@pytest.mark.parametrize(("text", "names"), BAD)
def test_bad_sweep_files_are_one_line_errors(
    text: str, names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    write(tmp_path, text, "bad.toml")
    rc = main(["sweep", "bad.toml", "--out", "out", "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, names)
    assert not (tmp_path / "out").exists()


def test_a_missing_ray_extra_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    path = write(tmp_path, TWO_VARIANTS)
    rc = main(["sweep", str(path), "--out", str(tmp_path / "out"), "--backend", "ray", "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, "pip install 'wallfollow[ray]'")
    assert not (tmp_path / "out").exists()


def test_a_grid_expands_into_named_variants(tmp_path: Path) -> None:
    grid = '\n[grid]\n"agent.gamma" = [0.1, 0.9]\nagent.lam = [0.0, 0.9]\n'
    sweep = load_sweep(write(tmp_path, HEADER + variant("short") + grid))
    assert sweep.variant_names == [
        "short, gamma=0.1, lam=0",
        "short, gamma=0.1, lam=0.9",
        "short, gamma=0.9, lam=0",
        "short, gamma=0.9, lam=0.9",
    ]
    assert sweep.variants[0].slug == "short-gamma-0.1-lam-0"
    cfg = sweep.config("robust", "short, gamma=0.9, lam=0", seed=7)
    assert (cfg.agent.gamma, cfg.agent.lam, cfg.seed, cfg.stages[0].episodes) == (0.9, 0.0, 7, 10)
    alone = load_sweep(
        write(tmp_path, HEADER + '[grid]\n"stages.0.episodes" = [1, 2]\n"stages.1.episodes" = [3]\n')
    )
    assert alone.variant_names == [
        "stages.0.episodes=1, stages.1.episodes=3",
        "stages.0.episodes=2, stages.1.episodes=3",
    ]


def test_appended_stages_go_through_the_config_loader(tmp_path: Path) -> None:
    text = (
        HEADER
        + variant("more")
        + '[[variants.append_stages]]\nname = "again"\nworld = "office"\nepisodes = 3\n'
    )
    sweep = load_sweep(write(tmp_path, text))
    stages = sweep.config("paper", "more", 0).stages
    assert [s.name for s in stages] == ["small_room", "office", "again"]
    assert stages[2] == StageConfig(
        name="again", world="office", episodes=3
    )  # the rest: StageConfig defaults


def test_names_and_seed_specs_read_back() -> None:
    assert slugify("γ 0.1 (paper)") == "gamma-0.1-paper"
    assert slugify("λ=0.9, α 0.5") == "lambda-0.9-alpha-0.5"
    assert seed_ranges([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8"
    with pytest.raises(WallfollowError, match="no such sweep file"):
        load_sweep("/nonexistent/sweep.toml")


def test_callers_can_override_bases_seeds_and_the_evaluation(tmp_path: Path) -> None:
    path = write(tmp_path, TWO_VARIANTS)
    sweep = load_sweep(
        path, base_overrides=["agent.gamma=0.5", "agent.alpha=0.2"], seeds=[4, 3], starts=1, cap_s=5
    )
    assert (sweep.seeds, sweep.starts, sweep.cap_s) == ((3, 4), 1, 5.0)
    cfg = sweep.config("paper", "α 0.5", 3)
    assert (cfg.agent.gamma, cfg.agent.alpha) == (0.5, 0.5)  # the variant's set applies after the base's
    with pytest.raises(WallfollowError, match=r"agent\.gama"):
        load_sweep(path, base_overrides=["agent.gama=0.5"])


def test_the_generalist_sweep_variants_are_the_generalist_config_as_it_was_and_is() -> None:
    """unseen_generalist's "generalist" variant (robust plus its changes) is unseen_combined's generalist
    before M6 but for the sonar region it took later (unseen_sonar), and unseen_combined's last variant is
    configs/generalist.toml, so the sweeps measured the shipped config's changes and not a look-alike's."""
    folder = Path(wallfollow.run.train.__file__).parents[1] / "configs" / "sweeps"
    cfg = load_sweep(folder / "unseen_generalist.toml").configs[("robust", "generalist")]
    combined = load_sweep(folder / "unseen_combined.toml").configs
    before = combined[("robust", "generalist before M6")]
    assert before.encoder.sonar == (6, 7) and cfg.encoder.sonar is None
    assert dataclasses.replace(cfg, name=before.name, encoder=before.encoder) == before
    shipped = load_config("generalist")
    assert dataclasses.replace(combined[("robust", "generalist")], name="generalist") == shipped
    assert shipped.encoder.sonar_clear_m == 0.5 and before.encoder.sonar_clear_m is None


def test_a_sweep_over_several_worlds_has_a_table_over_all_of_them(tmp_path: Path) -> None:
    """``all_worlds``: each seed's mean over the worlds, where the metric is defined; a seed is a clean
    follower there only when it is one in every world; intervals over seeds as in one world."""
    text = HEADER.replace('"small_room"]', '"small_room", "office"]') + variant("a")
    sweep = load_sweep(write(tmp_path, text))
    metrics = {
        0: {"small_room": {"cap_share": 1.0, "clean_follower": True, "stalls_per_100m": math.nan},
            "office": {"cap_share": 0.5, "clean_follower": False, "stalls_per_100m": 2.0}},
        1: {"small_room": {"cap_share": 0.9, "clean_follower": True, "stalls_per_100m": 1.0},
            "office": {"cap_share": 0.7, "clean_follower": True, "stalls_per_100m": 3.0}},
    }  # fmt: skip
    records = [
        {"base": b, "variant": "a", "seed": s, "metrics": m} for b in sweep.bases for s, m in metrics.items()
    ]
    table = aggregate(sweep, records)
    cells = table["all_worlds"]["paper"]["a"]
    assert cells["cap_share"]["values"] == {"0": 0.75, "1": 0.8}
    assert cells["cap_share"]["mean"] == pytest.approx(0.775) and cells["cap_share"]["n"] == 2
    assert cells["stalls_per_100m"]["values"] == {"0": 2.0, "1": 2.0}  # NaN in a world: the others
    assert cells["clean_follower"]["values"] == {"0": 0.0, "1": 1.0}
    assert "all_worlds" not in aggregate(load_sweep(write(tmp_path, HEADER + variant("a"), "one.toml")), [])


def test_sweeps_on_one_pool_run_a_shared_trial_once(
    pooled: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two sweeps that share a variant (the bases' own): run together, the shared trials train once, the
    second sweep's folder gets copies under its own variant name, and both tables are those of the sweeps
    run alone."""
    path, out = pooled
    other_text = (
        HEADER.replace('"tiny"', '"tiny2"') + variant("the base") + variant("α 0.3", "agent.alpha=0.3")
    )
    other = write(tmp_path, other_text, "tiny2.toml")
    alone = run_sweep(load_sweep(other), tmp_path / "alone", jobs=1, show_progress=False)
    trained = count_training(monkeypatch)
    pair = [(load_sweep(path), tmp_path / "a"), (load_sweep(other), tmp_path / "b")]
    results = run_sweeps(pair, jobs=1, show_progress=False)
    assert len(trained) == 6  # 4 trials of the first sweep, 2 of the second's 4
    assert [(r.trained, r.copied, r.skipped) for r in results] == [(8, 0, 0), (4, 4, 0)]
    assert outputs(tmp_path / "a") == outputs(out)
    assert outputs(tmp_path / "b") == outputs(tmp_path / "alone")
    assert results[1].table == alone.table
    for base in ("paper", "robust"):
        for seed in (0, 1):
            copied = tmp_path / "b" / base / "the-base" / f"seed-{seed}"
            source = tmp_path / "a" / base / "alpha-0.1-paper" / f"seed-{seed}"
            assert (copied / "episodes.csv").read_bytes() == (source / "episodes.csv").read_bytes()
            record = json.loads((copied / "result.json").read_text(encoding="utf-8"))
            assert (record["base"], record["variant"]) == (base, "the base")
            meta = json.loads((copied / "meta.json").read_text(encoding="utf-8"))
            assert (meta["base"], meta["variant"], meta["seed"]) == (base, "the base", seed)
