"""``wallfollow train`` and ``wallfollow evaluate``: the run directory they write and read, and bad input as
one line on stderr with exit code 2."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.config_io import apply_overrides, load_config, to_toml
from wallfollow.run.rundir import EPISODE_FIELDS

TINY_SETS = ["stages.0.episodes=3", "stages.1.episodes=1", "stages.1.max_episode_s=10"]
ENDS = {"stall", "lost_wall", "time"}


def _set_args(sets: list[str]) -> list[str]:
    return [arg for s in sets for arg in ("--set", s)]


def _train_args(out: Path, *extra: str) -> list[str]:
    return ["train", "--config", "paper", "--out", str(out), *_set_args(TINY_SETS), "--quiet", *extra]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "wallfollow.app.cli", *args], capture_output=True, text=True, timeout=300
    )


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One tiny training run, shared by the evaluate tests."""
    out = tmp_path_factory.mktemp("cli") / "run"
    assert main(_train_args(out)) == 0
    return out


def test_train_writes_the_run_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """train writes a loadable resolved config.toml equal to the config used, meta.json, episodes.csv and
    q/*.npz, and prints states/s, simulated hours and the real-time factor."""
    out = tmp_path / "run"
    assert main(_train_args(out)) == 0
    printed = capsys.readouterr().out
    assert "states/s" in printed
    assert "simulated hours" in printed
    assert "x real time" in printed
    assert str(out) in printed

    expected = apply_overrides(load_config("paper"), TINY_SETS)
    assert load_config(out / "config.toml") == expected
    assert (out / "config.toml").read_text(encoding="utf-8").count("[[stages]]") == 2

    meta = json.loads((out / "meta.json").read_text(encoding="utf-8"))
    assert meta["config"] == "paper" and meta["seed"] == 0
    assert meta["episodes"] == 4
    assert meta["states"] >= 4
    for key in ("wallfollow", "python", "numpy", "numba", "started", "finished", "wall_s", "sim_s"):
        assert key in meta
    assert meta["states_per_s"] > 0 and meta["realtime_factor"] > 0

    lines = (out / "episodes.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0] == ",".join(EPISODE_FIELDS)
    assert len(lines) == 1 + 4
    assert [p.name for p in sorted((out / "q").glob("*.npz"))] == ["00004.npz"]


def test_seed_flag_overrides_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--seed N is the config's seed in the written config and meta."""
    out = tmp_path / "run"
    assert main([*_train_args(out), "--seed", "5"]) == 0
    assert load_config(out / "config.toml").seed == 5
    assert json.loads((out / "meta.json").read_text(encoding="utf-8"))["seed"] == 5


def test_existing_run_dir_refused_then_forced(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Without --force an existing run is left byte-identical and the error is one line (exit 2);
    with --force the directory is replaced (a stray file goes, the new config is written)."""
    out = tmp_path / "run"
    assert main(_train_args(out)) == 0
    before = _tree_bytes(out)
    capsys.readouterr()
    assert main(_train_args(out, "--seed", "9")) == 2
    err = capsys.readouterr().err
    assert_one_line_error(2, err, str(out))
    assert "--force" in err
    assert _tree_bytes(out) == before

    (out / "stray.txt").write_text("old", encoding="utf-8")
    assert main(_train_args(out, "--seed", "9", "--force")) == 0
    assert not (out / "stray.txt").exists()
    assert load_config(out / "config.toml").seed == 9


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("agent.alpha=0", "agent.alpha"),
        ("agent.lam=1.5", "agent.lam"),
        ("nope=1", "nope"),
        ("stages.0.world=missing.world", "stages.0.world"),
        ("agent.gamm=0.1", "agent.gamm"),
        ("stages.0.episodes=1.5", "stages.0.episodes"),
    ],
)
def test_bad_set_is_one_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], override: str, key: str
) -> None:
    """A bad --set exits 2 with one stderr line naming the key, no traceback, and creates no run dir."""
    out = tmp_path / "run"
    rc = main(["train", "--out", str(out), "--set", override, "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, key)
    assert not out.exists()


def _open_world(folder: Path) -> Path:
    """A 10 m x 10 m empty room with a thin border wall, as a Stage world file plus bitmap in ``folder``."""
    pixels = np.full((200, 200), 255, dtype=np.uint8)
    pixels[:2, :] = pixels[-2:, :] = 0
    pixels[:, :2] = pixels[:, -2:] = 0
    Image.fromarray(pixels, mode="L").save(folder / "open.png")
    world = folder / "open.world"
    world.write_text(
        'floorplan\n(\n  name "open"\n  bitmap "open.png"\n  size [ 10 10 0.5 ]\n)\n', encoding="utf-8"
    )
    return world


def test_relative_world_path_in_set_survives_in_the_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--set stages.0.world=open.world`` (relative to the cwd) trains, and the run's config.toml still
    names that world when loaded from elsewhere (config files resolve worlds relative to themselves)."""
    world = _open_world(tmp_path)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    assert main([*_train_args(out), "--set", "stages.0.world=open.world"]) == 0
    capsys.readouterr()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg = load_config(out / "config.toml")
    assert Path(cfg.stages[0].world).resolve() == world.resolve()
    rc = main(["evaluate", str(out), "--world", "small_room", "--episodes", "1", "--max-s", "1"])
    assert rc == 0, capsys.readouterr().err


def test_bad_set_end_to_end(tmp_path: Path) -> None:
    """The same through a real process: exit 2, one line, no traceback, no directory."""
    out = tmp_path / "run"
    proc = _cli("train", "--out", str(out), "--set", "agent.lam=1.5", "--quiet")
    assert_one_line_error(proc.returncode, proc.stderr, "agent.lam")
    assert proc.stdout == ""
    assert not out.exists()


def test_bad_config_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A malformed --config file exits 2 naming the file."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[agent\n", encoding="utf-8")
    rc = main(["train", "--config", str(bad), "--out", str(tmp_path / "run"), "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, str(bad))
    assert not (tmp_path / "run").exists()


def test_train_and_evaluate_end_to_end(tmp_path: Path) -> None:
    """A real process trains a tiny run, then evaluates it with --json."""
    out = tmp_path / "run"
    proc = _cli(*_train_args(out))
    assert proc.returncode == 0, proc.stderr
    assert "states/s" in proc.stdout
    assert (out / "q" / "00004.npz").is_file()
    proc = _cli("evaluate", str(out), "--world", "small_room", "--episodes", "2", "--max-s", "5", "--json")
    assert proc.returncode == 0, proc.stderr
    episodes = json.loads(proc.stdout)["episodes"]
    assert len(episodes) == 2
    assert all(e["end"] in ENDS and e["sim_s"] <= 5.0 for e in episodes)


def _evaluate_json(source: Path, capsys: pytest.CaptureFixture[str]) -> list[dict[str, object]]:
    rc = main(["evaluate", str(source), "--world", "small_room", "--episodes", "2", "--max-s", "5", "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    episodes: list[dict[str, object]] = json.loads(captured.out)["episodes"]
    return episodes


def test_evaluate_run_dir_json(trained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """evaluate RUN --json prints {"episodes": [{sim_s, distance_m, end}, ...]}, one per start, capped."""
    episodes = _evaluate_json(trained, capsys)
    assert len(episodes) == 2
    for e in episodes:
        assert set(e) == {"sim_s", "distance_m", "end"}
        assert e["end"] in ENDS
        assert isinstance(e["sim_s"], float) and 0.0 < e["sim_s"] <= 5.0
        assert isinstance(e["distance_m"], float) and e["distance_m"] >= 0.0


def test_evaluate_is_deterministic(trained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The evaluation seed fixes the start poses and tie-breaks: the same command prints the same."""
    assert _evaluate_json(trained, capsys) == _evaluate_json(trained, capsys)


def test_evaluate_bare_npz(trained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A bare Q snapshot file works too (with the paper config), giving the same as its run dir."""
    assert _evaluate_json(trained / "q" / "00004.npz", capsys) == _evaluate_json(trained, capsys)


def test_evaluate_text_output(trained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Without --json: a title, a table header, one row per start ending with how it ended, a summary
    line (time in band, the share reaching the cap next to it with its stalls and lost walls, stalls per
    100 m) and where it was saved."""
    argv = ["evaluate", str(trained), "--world", "office", "--episodes", "3", "--max-s", "5", "--no-save"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 + 1 + 3 + 1
    assert lines[1].split()[:3] == ["start", "x", "[m]"] and lines[1].split()[-2:] == ["band", "end"]
    rows = [line.split() for line in lines[2:5]]
    assert [int(r[0]) for r in rows] == [0, 1, 2] and all(r[-1] in ENDS for r in rows)
    assert all(0.0 <= float(r[-2]) <= 1.0 for r in rows)  # the share of states in the band
    summary = lines[5]
    assert summary.startswith("time in band ") and "stalls per 100 m" in summary
    capped = sum(r[-1] == "time" for r in rows)
    stalls, lost = (sum(r[-1] == end for r in rows) for end in ("stall", "lost_wall"))
    band = summary.split(", ", 1)[1]  # the cap share right after time in band, stalls and lost walls in it
    assert band.startswith(f"{capped}/3 ({capped / 3:.0%}) reached the 5 s cap ({stalls} stall")
    assert f" {lost} lost wall" in band
    assert not (trained / "eval" / "4-office.json").exists()  # --no-save


def test_evaluate_saves_into_the_run_and_plot_draws_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """evaluate RUN writes RUN/eval/EPISODE-WORLD.json (what ran, metrics, ends) and .npz (trajectories),
    the format reproduce writes; plot then draws the trajectories it finds there."""
    run = tmp_path / "run"
    assert main(_train_args(run)) == 0
    argv = ["evaluate", str(run), "--world", "small_room", "--episodes", "2", "--max-s", "5", "--seed", "3"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    record = json.loads((run / "eval" / "4-small_room.json").read_text(encoding="utf-8"))
    assert f"wrote {run / 'eval' / '4-small_room.json'}" in out
    assert {k: record[k] for k in ("q", "episode", "world", "starts", "max_s", "eval_seed")} == {
        "q": "00004.npz", "episode": 4, "world": "small_room", "starts": 2, "max_s": 5.0, "eval_seed": 3,
    }  # fmt: skip
    assert len(record["ends"]) == 2 and set(record["ends"]) <= ENDS
    for key in ("time_in_band", "stalls_per_100m", "coverage", "clean_follower", "zero_q_share"):
        assert key in record["metrics"]
    assert 0.0 <= record["metrics"]["coverage"] <= 1.0  # measured against the world's wall line
    with np.load(run / "eval" / "4-small_room.npz") as data:
        assert list(data["ends"]) == record["ends"] and data["steps"].size == 2
        assert data["poses"].shape == (int(data["steps"].sum()) + 2, 3)
    # --json prints what it printed before and says where it saved on stderr
    assert main([*argv, "--json"]) == 0
    captured = capsys.readouterr()
    assert set(json.loads(captured.out)) == {"q", "world", "episodes"} and "wrote" in captured.err
    assert main(["plot", str(run), "--no-evaluate"]) == 0
    printed = capsys.readouterr().out
    figure = run / "figures" / "trajectories-4-small_room.png"
    assert f"wrote {figure}" in printed and "no evaluation" not in printed
    with Image.open(figure) as im:
        assert im.format == "PNG" and im.size[0] > 300


def test_plot_evaluates_a_run_that_has_no_evaluation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A run straight from train gets its trajectories too: plot evaluates the final Q in the last
    stage's world first, keeping the files, and says so."""
    run = tmp_path / "run"
    assert main(_train_args(run, "--set", "stages.1.world=small_room")) == 0
    capsys.readouterr()
    assert main(["plot", str(run)]) == 0
    printed = capsys.readouterr().out
    assert "no evaluation" in printed and "small_room" in printed
    assert (run / "eval" / "4-small_room.npz").is_file() and (run / "eval" / "4-small_room.json").is_file()
    assert (run / "figures" / "trajectories-4-small_room.png").is_file()


def test_evaluate_a_world_file_is_kept_under_its_stem_and_plotted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], trained: Path
) -> None:
    """A world file's evaluation is named by the file's stem; the record keeps its path for plot."""
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    shutil.rmtree(run / "eval", ignore_errors=True)
    world = _open_world(tmp_path)
    assert main(["evaluate", str(run), "--world", str(world), "--episodes", "1", "--max-s", "3"]) == 0
    record = json.loads((run / "eval" / f"4-{world.stem}.json").read_text(encoding="utf-8"))
    assert record["world"] == world.stem and record["world_path"] == str(world.resolve())
    assert main(["plot", str(run)]) == 0
    assert (run / "figures" / f"trajectories-4-{world.stem}.png").is_file()
    assert "no evaluation" not in capsys.readouterr().out


def test_evaluate_a_bare_npz_saves_nothing(
    tmp_path: Path, trained: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bare = tmp_path / "q.npz"
    shutil.copy(trained / "q" / "00004.npz", bare)
    assert main(["evaluate", str(bare), "--world", "small_room", "--episodes", "1", "--max-s", "3"]) == 0
    assert "not saved" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.npz"]


def _npz_bytes(**arrays: np.ndarray[tuple[int, ...], np.dtype[np.generic]]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def _write_bad_sources(tmp_path: Path) -> dict[str, Path]:
    good = _npz_bytes(q=np.zeros((81, 3)))
    paths: dict[str, Path] = {}

    def put(name: str, data: bytes) -> None:
        paths[name] = tmp_path / name
        paths[name].write_bytes(data)

    put("junk.npz", b"this is not a numpy file at all")
    put("truncated.npz", good[: len(good) // 2])
    put("empty.npz", b"")
    put("shape.npz", _npz_bytes(q=np.zeros((81, 4))))
    put("states.npz", _npz_bytes(q=np.zeros((27, 3))))
    put("int.npz", _npz_bytes(q=np.zeros((81, 3), dtype=np.int64)))
    put("nan.npz", _npz_bytes(q=np.full((81, 3), np.nan)))
    put("noq.npz", _npz_bytes(values=np.zeros((81, 3))))
    put("objq.npz", _npz_bytes(q=np.array([{"a": 1}, None], dtype=object)))
    obj = io.BytesIO()
    np.save(obj, np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    put("object.npy", obj.getvalue())
    plain = io.BytesIO()
    np.save(plain, np.zeros((81, 3)))
    put("plain.npy", plain.getvalue())
    paths["missing.npz"] = tmp_path / "missing.npz"
    return paths


BAD_SOURCES = [
    "junk.npz", "truncated.npz", "empty.npz", "shape.npz", "states.npz", "int.npz", "nan.npz", "noq.npz",
    "objq.npz", "object.npy", "plain.npy", "missing.npz",
]  # fmt: skip


@pytest.mark.parametrize("name", BAD_SOURCES)
def test_evaluate_bad_q_file_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    """A corrupt, truncated, wrong-shape, non-finite, pickled-object or plain .npy Q source exits 2 with one
    stderr line naming the file (never unpickles, never a traceback)."""
    path = _write_bad_sources(tmp_path)[name]
    rc = main(["evaluate", str(path), "--world", "small_room", "--episodes", "1", "--max-s", "1"])
    assert_one_line_error(rc, capsys.readouterr().err, str(path))


def test_evaluate_pickled_object_end_to_end(tmp_path: Path) -> None:
    """Through a real process, a pickled object array is refused in one line."""
    path = _write_bad_sources(tmp_path)["object.npy"]
    proc = _cli("evaluate", str(path), "--world", "small_room", "--episodes", "1", "--max-s", "1")
    assert_one_line_error(proc.returncode, proc.stderr, str(path))


def test_evaluate_run_dir_without_snapshots(
    trained: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A run directory with a config but no q/*.npz exits 2 with one line."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_bytes((trained / "config.toml").read_bytes())
    rc = main(["evaluate", str(run), "--world", "small_room", "--episodes", "1", "--max-s", "1"])
    assert_one_line_error(rc, capsys.readouterr().err, str(run))


def test_evaluate_bad_world_is_one_line(trained: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown --world exits 2 with one line naming it."""
    rc = main(["evaluate", str(trained), "--world", "nowhere", "--episodes", "1", "--max-s", "1"])
    assert_one_line_error(rc, capsys.readouterr().err, "nowhere")


# --- many seeds in lockstep ----------------------------------------------------------------------------


def _learning_bytes(run: Path) -> dict[str, bytes]:
    """What learning wrote: meta.json and the checkpoint hold wall times, so of the checkpoint only its
    learning state is kept; the lock file is not content."""
    skip = ("meta.json", "checkpoint.npz", ".wallfollow-lock")  # (a --seeds run is locked at its root)
    out = {k: v for k, v in _tree_bytes(run).items() if k not in skip}
    with np.load(run / "checkpoint.npz") as ck:
        for key in ("q", "visits", "rng_state", "episodes_csv", "replay_starts"):
            out[f"checkpoint:{key}"] = ck[key].tobytes()
    return out


def test_train_seeds_equals_each_seed_alone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--seeds 0-3`` writes DIR/seed-N/ for each, byte for byte what training that seed alone writes."""
    sets = [*TINY_SETS, "stages.0.episodes=12"]
    argv = ["train", "--config", "paper", *_set_args(sets), "--quiet"]
    assert main([*argv, "--seeds", "0-3", "--out", str(tmp_path / "many")]) == 0
    assert "by 4 learners" in capsys.readouterr().out
    made = sorted(p.name for p in (tmp_path / "many").iterdir())
    assert made == [".wallfollow-lock", ".wallfollow-run", *(f"seed-{i}" for i in range(4))]
    for seed in range(4):
        assert main([*argv, "--seed", str(seed), "--out", str(tmp_path / f"one{seed}")]) == 0
        many = _learning_bytes(tmp_path / "many" / f"seed-{seed}")
        assert many == _learning_bytes(tmp_path / f"one{seed}"), seed
        meta = json.loads((tmp_path / "many" / f"seed-{seed}" / "meta.json").read_text())
        assert meta["seed"] == seed and meta["trained_with_seeds"] == [0, 1, 2, 3]
    # all the seeds' runs resume together: nothing is left to do
    assert main(["train", "--resume", str(tmp_path / "many")]) == 0
    assert "already finished" in capsys.readouterr().out


def test_train_seeds_bad_spec_and_existing_dirs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for spec in ("3-1", "a", "0,,2", "-4"):
        rc = main(["train", "--seeds", spec, "--out", str(tmp_path / "x"), "--quiet"])
        assert_one_line_error(rc, capsys.readouterr().err, "--seeds")
    assert not (tmp_path / "x").exists()
    (tmp_path / "y" / "seed-1").mkdir(parents=True)
    rc = main(["train", *_set_args(TINY_SETS), "--seeds", "0-2", "--out", str(tmp_path / "y"), "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, f"{tmp_path / 'y'}: exists")
    assert sorted(p.name for p in (tmp_path / "y").iterdir()) == ["seed-1"]  # nothing else created


def test_a_curriculum_of_no_episodes_still_writes_its_q(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The hand-written rule needs no training: zero episodes still give a run with its (rule) Q table."""
    sets = ["agent.algorithm=hand_written", "stages.0.episodes=0", "stages.1.episodes=0"]
    assert main(["train", *_set_args(sets), "--out", str(tmp_path / "rule"), "--quiet"]) == 0
    assert "trained 0 episodes" in capsys.readouterr().out
    with np.load(tmp_path / "rule" / "q" / "00000.npz") as data:
        assert (data["q"].sum(axis=1) == 1.0).all()  # one 1 per state: the rule


def test_evaluate_runs_the_averaged_policy_and_says_so(tmp_path: Path) -> None:
    """A run trained with policy_snapshots > 1 is evaluated with q/policy.npz, saved under the last
    snapshot's episode with "q": "policy.npz" in its record."""
    run = tmp_path / "run"
    assert main(_train_args(run, "--set", "snapshot_every=2", "--set", "policy_snapshots=2")) == 0
    assert (run / "q" / "policy.npz").is_file()
    argv = ["evaluate", str(run), "--world", "small_room", "--episodes", "1", "--max-s", "5", "--json"]
    assert main(argv) == 0
    record = json.loads((run / "eval" / "4-small_room.json").read_text(encoding="utf-8"))
    assert (record["q"], record["episode"]) == ("policy.npz", 4)


def test_policy_snapshots_left_unset_stays_out_of_config_toml() -> None:
    """Unset, policy_snapshots is not written, so the configs of runs made before it hash the same."""
    paper = load_config("paper")
    assert paper.policy_snapshots is None and paper.policy_snapshot_count == 1
    assert "policy_snapshots" not in to_toml(paper)
    assert "policy_snapshots = 3" in to_toml(apply_overrides(paper, ["policy_snapshots=3"]))
