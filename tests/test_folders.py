"""The folders wallfollow writes: marked, locked by one writer, created complete and replaced whole."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

import pytest

from wallfollow.errors import WallfollowError
from wallfollow.run.folders import (
    LOCK_NAME,
    MARKER_NAME,
    FolderLock,
    create_staged,
    read_marker,
    remove_leftovers,
    remove_temp_files,
    write_marker,
)
from wallfollow.version import __version__


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _fill(text: str) -> Callable[[Path], None]:
    def fill(staging: Path) -> None:
        (staging / "data.txt").write_text(text, encoding="utf-8")

    return fill


def test_a_new_folder_is_marked_locked_and_complete(tmp_path: Path) -> None:
    out = tmp_path / "a" / "run"
    lock = create_staged(out, "run", "train", force=False, fill=_fill("one"))
    assert read_marker(out) == {"kind": "run", "by": "train", "wallfollow": __version__}
    assert json.loads((out / MARKER_NAME).read_text()) == read_marker(out)
    assert (out / "data.txt").read_text() == "one"
    assert (out / LOCK_NAME).read_text() == f"pid {os.getpid()}, train\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["run"]  # no staging left
    with pytest.raises(
        WallfollowError, match=rf"being written by another wallfollow process \(pid {os.getpid()}"
    ):
        FolderLock.take(out, "resume")
    lock.release()
    assert (out / LOCK_NAME).read_text() == ""
    FolderLock.take(out, "resume").release()


def test_an_empty_folder_is_taken_without_force(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    create_staged(tmp_path / "run", "run", "train", force=False, fill=_fill("x")).release()
    assert (tmp_path / "run" / "data.txt").exists()


def test_force_replaces_a_marked_folder_whole(tmp_path: Path) -> None:
    out = tmp_path / "run"
    create_staged(out, "run", "train", force=False, fill=_fill("old")).release()
    (out / "stray.txt").write_text("from the old run", encoding="utf-8")
    with pytest.raises(
        WallfollowError, match="exists; use --resume to continue it or use --force to replace it whole"
    ):
        create_staged(out, "run", "train", force=False, fill=_fill("new"))
    create_staged(out, "run", "train", force=True, fill=_fill("new")).release()
    assert (out / "data.txt").read_text() == "new"
    assert not (out / "stray.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # the old one aside is deleted


def test_force_refuses_a_folder_wallfollow_did_not_make(tmp_path: Path) -> None:
    thesis = tmp_path / "thesis"
    (thesis / "chapters").mkdir(parents=True)
    (thesis / "chapters" / "one.tex").write_text("years of work", encoding="utf-8")
    before = _tree(thesis)
    for force in (False, True):
        with pytest.raises(WallfollowError, match="not a folder wallfollow made"):
            create_staged(thesis, "run", "train", force=force, fill=_fill("new"))
    assert _tree(thesis) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]
    afile = tmp_path / "afile"
    afile.write_text("keep", encoding="utf-8")
    with pytest.raises(WallfollowError, match="is a file"):
        create_staged(afile, "run", "train", force=True)
    assert afile.read_text() == "keep"


@pytest.mark.parametrize("where", [".", "..", "~", "/"])
def test_force_refuses_the_working_directory_its_parents_and_home(
    where: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cwd = tmp_path / "work" / "here"
    cwd.mkdir(parents=True)
    write_marker(cwd, "run", "train")  # even a marked working directory
    write_marker(cwd.parent, "run", "train")
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("HOME", str(tmp_path / "work"))
    path = Path(where).expanduser()
    before = _tree(tmp_path)
    with pytest.raises(WallfollowError, match=r"working directory or one of its parents|home folder"):
        create_staged(path, "run", "train", force=True, fill=_fill("new"))
    assert _tree(tmp_path) == before


def test_a_writer_refuses_to_replace_a_folder_another_writer_holds(tmp_path: Path) -> None:
    out = tmp_path / "run"
    holder = create_staged(out, "run", "train", force=False, fill=_fill("first"))
    with pytest.raises(WallfollowError, match=r"run: is being written by .*pid \d+, train"):
        create_staged(out, "run", "train", force=True, fill=_fill("second"))
    assert (out / "data.txt").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    holder.release()


def test_leftovers_of_killed_writers_are_removed(tmp_path: Path) -> None:
    out = tmp_path / "run"
    create_staged(out, "run", "train", force=False).release()
    dead = tmp_path / ".run.new99999"  # a staging folder whose writer died: marked, unlocked
    dead.mkdir()
    write_marker(dead, "run", "train")
    live = tmp_path / ".run.new99998"  # one whose writer is alive (holds its lock)
    live.mkdir()
    write_marker(live, "run", "train")
    live_lock = FolderLock.take(live, "train")
    foreign = tmp_path / ".run.old12"  # not ours: no marker
    foreign.mkdir()
    remove_leftovers(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run.new99998", ".run.old12", "run"]
    live_lock.release()
    (out / "q").mkdir()
    for name in (".00050.npz.tmp4242", "q/.00050.npz.tmp4242", "q/00050.npz", ".notes.tmp", "keep.tmp1"):
        (out / name).write_bytes(b"x")
    removed = remove_temp_files(out)
    assert sorted(str(p.relative_to(out)) for p in removed) == [".00050.npz.tmp4242", "q/.00050.npz.tmp4242"]
    assert (
        (out / "q" / "00050.npz").exists() and (out / ".notes.tmp").exists() and (out / "keep.tmp1").exists()
    )


def test_a_failed_fill_leaves_nothing(tmp_path: Path) -> None:
    def fail(staging: Path) -> None:
        (staging / "half").write_text("x", encoding="utf-8")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        create_staged(tmp_path / "run", "run", "train", force=False, fill=fail)
    assert list(tmp_path.iterdir()) == []
