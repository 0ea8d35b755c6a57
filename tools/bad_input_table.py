"""The table of every bad input tried (``tests/bad_inputs.py``), each run in a fresh process: the message
it gets, its exit code, and whether the contract held (one line on stderr, no traceback, every file that
was there before byte-identical). Then the OS errors (a full and a read-only tmpfs, when run as root), a
closed stdout, and the Gymnasium envs' refusals. Prints Markdown.

    .venv/bin/python tools/bad_input_table.py > bad-inputs.md
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.bad_inputs import CASES, ENV_CASES, TINY, WARNINGS, Case
from wallfollow.errors import WallfollowError

CLI = [sys.executable, "-m", "wallfollow.app.cli"]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ").strip()


def _run(case: Case, tmp: Path) -> tuple[int, str, str, bool]:
    (tmp / "home").mkdir()
    holder = case.setup(tmp) if case.setup is not None else None
    before = _files(tmp)
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    env = {**os.environ, "HOME": str(tmp / "home")}
    proc = subprocess.run([*CLI, *argv], cwd=tmp, env=env, capture_output=True, text=True, timeout=600)
    after = _files(tmp)
    kept = {k: after.get(k) for k in before} == before
    del holder
    return proc.returncode, proc.stdout, proc.stderr, kept


def _row(name: str, argv: tuple[str, ...], message: str, code: object, ok: bool) -> str:
    shown = " ".join(a.replace("{tmp}/", "") for a in argv if not a.startswith(tuple(TINY)) and a != "--set")
    return f"| {_cell(name)} | `{_cell(shown)}` | {_cell(message)} | {code} | {'yes' if ok else '**NO**'} |"


def cli_rows() -> Iterator[str]:
    for case in CASES:
        with tempfile.TemporaryDirectory() as folder:
            rc, _, err, kept = _run(case, Path(folder))
        lines = err.splitlines()
        ok = rc == 2 and len(lines) == 1 and "Traceback" not in err and case.words in err and kept
        yield _row(case.name, case.argv, err.replace(folder, "DIR"), rc, ok)
    for case in WARNINGS:
        with tempfile.TemporaryDirectory() as folder:
            rc, out, err, kept = _run(case, Path(folder))
        warning = next((line for line in out.splitlines() if case.words in line), "(no warning)")
        yield _row(case.name, case.argv, f"warning: {warning.strip()}", rc, rc == 0 and kept and err == "")


@contextmanager
def _tmpfs(where: Path, size: str) -> Iterator[Path]:
    where.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], check=True)
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def os_rows() -> Iterator[str]:
    """A full disk and a read-only one (tmpfs; root only), then a closed pipe."""
    sets = [a for s in [*TINY[:1], "stages.0.episodes=60", "snapshot_every=1"] for a in ("--set", s)]
    if os.geteuid() == 0:
        with tempfile.TemporaryDirectory() as folder, _tmpfs(Path(folder) / "disk", "160k") as disk:
            argv = ("train", *sets, "--out", "disk/run", "--quiet")
            proc = subprocess.run([*CLI, *argv], cwd=folder, capture_output=True, text=True)
            left = [p for p in disk.rglob(".*") if ".tmp" in p.name or ".new" in p.name]
            ok = proc.returncode == 2 and len(proc.stderr.splitlines()) == 1 and not left
            yield _row("a full disk (160 kB tmpfs) mid-run", argv, proc.stderr, proc.returncode, ok)
            subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
            for argv in (("train", "--resume", "disk/run"), ("train", "--out", "disk/other", "--quiet")):
                proc = subprocess.run([*CLI, *argv], cwd=folder, capture_output=True, text=True)
                ok = proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
                yield _row("a read-only disk", argv, proc.stderr, proc.returncode, ok)
            subprocess.run(["mount", "-o", "remount,rw,size=8m", str(disk)], check=True)
            proc = subprocess.run(
                [*CLI, "train", "--resume", "disk/run"], cwd=folder, capture_output=True, text=True
            )
            back = ("train", "--resume", "disk/run")
            yield _row("... then space is back", back, "(resumed)", proc.returncode, proc.returncode == 0)
    with tempfile.TemporaryDirectory() as folder:
        q = Path(folder) / "q.npz"
        subprocess.run(
            [sys.executable, "-c", f"import numpy as np; np.savez({str(q)!r}, q=np.zeros((81, 3)))"]
        )
        argv = ("evaluate", str(q), "--world", "small_room", "--episodes", "2")
        child = subprocess.Popen([*CLI, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert child.stdout is not None
        child.stdout.close()  # `| head` gone before the first line
        _, err = child.communicate()
        shown = ("evaluate", "q.npz", "--world", "small_room", "| (reader gone)")
        yield _row(
            "stdout closed by its reader", shown, err or "(nothing: quiet)", child.returncode, err == ""
        )


def env_rows() -> Iterator[str]:
    for name, call in ENV_CASES:
        try:
            call()
            message, ok = "(accepted)", False
        except WallfollowError as exc:
            message, ok = f"WallfollowError: {exc}", True
        yield f"| {_cell(name)} | Python | {_cell(message)} | - | {'yes' if ok else '**NO**'} |"


def main() -> None:
    print("| bad input | command | message (stderr) | exit | contract held |")
    print("|---|---|---|---|---|")
    for rows in (cli_rows(), os_rows(), env_rows()):
        for row in rows:
            print(row, flush=True)


if __name__ == "__main__":
    main()
