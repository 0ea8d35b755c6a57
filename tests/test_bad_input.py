"""Every bad input of ``tests/bad_inputs.py``: exit 2, one line on stderr naming what is wrong, no
traceback, and every file that was on disk before byte-identical after (a refused writer may leave only
an empty lock file in a run it did not write)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tests.bad_inputs import CASES, ENV_CASES, WARNINGS, Case
from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.errors import WallfollowError


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _run(case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[int, dict[str, bytes], Any]:
    (tmp_path / "home").mkdir()
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    holder = case.setup(tmp_path) if case.setup is not None else None
    before = _files(tmp_path)
    rc = main([arg.replace("{tmp}", str(tmp_path)) for arg in case.argv])
    return rc, before, holder


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_bad_input_is_one_line_and_changes_nothing(
    case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, before, _holder = _run(case, tmp_path, monkeypatch)
    assert_one_line_error(rc, capsys.readouterr().err, case.words)
    after = _files(tmp_path)
    assert {name: after.get(name) for name in before} == before
    assert all(Path(name).name == ".wallfollow-lock" and not after[name] for name in set(after) - set(before))


@pytest.mark.parametrize("case", WARNINGS, ids=lambda c: c.name)
def test_questionable_but_legal_input_is_warned_about(
    case: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, _, _ = _run(case, tmp_path, monkeypatch)
    assert rc == 0 and case.words in capsys.readouterr().out


@pytest.mark.parametrize(("name", "call"), ENV_CASES, ids=[name for name, _ in ENV_CASES])
def test_env_misuse_is_a_wallfollow_error(name: str, call: Callable[[], Any]) -> None:
    with pytest.raises(WallfollowError):
        call()
