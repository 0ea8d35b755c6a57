"""Output folders of ``reproduce`` and ``sweep``: a reproduce ``--out`` is replaced whole (built under a
temporary name, then swapped in) or refused without ``--force``, never merged; a sweep's output is marked
and locked while it runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.errors import WallfollowError
from wallfollow.experiments.sweep import load_sweep, run_sweep
from wallfollow.run.folders import claim_folder, read_marker, write_marker

TINY = ["stages.0.episodes=5", "stages.1.episodes=1", "snapshot_every=5", "stages.0.max_episode_s=10",
        "stages.1.max_episode_s=10"]  # fmt: skip
EVAL = ["--starts", "1", "--cap-small-room", "5", "--cap-office", "5", "--cap-hospital", "5", "--quiet"]


def _reproduce(out: Path, *extra: str, seeds: int = 1) -> int:
    sets = [a for s in TINY for a in ("--set", s)]
    argv = ["reproduce", "--seeds", str(seeds), "--out", str(out), "--jobs", "1", "--configs", "paper"]
    return main([*argv, *sets, *EVAL, *extra])


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_reproduce_replaces_its_output_whole_or_refuses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rep"
    assert _reproduce(out, seeds=2) == 0
    marker = read_marker(out)
    assert marker is not None and (marker["kind"], marker["by"]) == ("reproduce", "reproduce")
    (out / "notes.txt").write_text("from the older output\n", encoding="utf-8")
    before = _files(out)
    capsys.readouterr()
    assert _reproduce(out) == 2  # without --force: refused, nothing touched
    assert_one_line_error(2, capsys.readouterr().err, f"{out}: exists; use --force to replace it whole")
    assert _files(out) == before
    assert _reproduce(out, "--force") == 0  # a 1-seed rerun: the older seed-1 and notes are gone
    assert sorted(p.name for p in (out / "paper").iterdir()) == ["seed-0"]
    assert not (out / "notes.txt").exists() and (out / "report.md").is_file()
    runs = [(r["config"], r["seed"]) for r in json.loads((out / "results.json").read_text())]
    assert runs == [("paper", 0), ("hand_written", 0)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # no staging or old folder left


def test_reproduce_refuses_a_folder_it_did_not_make(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "draft.tex").write_text("years of work\n", encoding="utf-8")
    assert _reproduce(tmp_path / "thesis", "--force") == 2
    assert_one_line_error(2, capsys.readouterr().err, "not a folder wallfollow made")
    assert _files(tmp_path) == {"thesis/draft.tex": b"years of work\n"}


def test_a_sweep_output_is_marked_and_one_sweep_at_a_time(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    lock = claim_folder(out, "sweep", "sweep")
    assert read_marker(out) is not None and read_marker(out)["kind"] == "sweep"  # type: ignore[index]
    sweep = load_sweep(Path("src/wallfollow/configs/sweeps/gamma_lambda.toml"))
    with pytest.raises(
        WallfollowError, match=r"being written by another wallfollow process \(pid \d+, sweep\)"
    ):
        run_sweep(sweep, out, show_progress=False)
    lock.release()
    claim_folder(out, "sweep", "sweep").release()  # free again


def test_a_sweep_refuses_folders_that_are_not_sweep_outputs(tmp_path: Path) -> None:
    (tmp_path / "thesis").mkdir()
    (tmp_path / "thesis" / "draft.tex").write_text("x", encoding="utf-8")
    with pytest.raises(WallfollowError, match="not a sweep output wallfollow made"):
        claim_folder(tmp_path / "thesis", "sweep", "sweep")
    (tmp_path / "rep").mkdir()
    write_marker(tmp_path / "rep", "reproduce", "reproduce")
    with pytest.raises(WallfollowError, match="holds a wallfollow reproduce, not a sweep"):
        claim_folder(tmp_path / "rep", "sweep", "sweep")
    older = tmp_path / "older"  # a sweep's output from before the markers
    older.mkdir()
    (older / "sweep.json").write_text("{}", encoding="utf-8")
    claim_folder(older, "sweep", "sweep", legacy_files=("sweep.json",)).release()
    assert read_marker(older) is not None
