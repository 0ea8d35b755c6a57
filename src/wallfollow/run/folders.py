"""Folders wallfollow writes (a run directory, the root of a ``--seeds`` run, a reproduce or sweep
output): a marker that says what made each, one writer at a time, and replacement as a whole.

- ``.wallfollow-run`` (JSON: kind, command, version) marks a folder wallfollow made. ``--force``
  replaces only a marked folder, and never ``.``, a parent of the working directory, the home folder
  or ``/``: anything else is refused in one line that names the folder and why.
- ``.wallfollow-lock`` is locked with ``fcntl.flock`` by the one process writing the folder and holds
  its pid; the kernel releases the lock when that process ends, even by SIGKILL, so no lock goes stale.
- A new folder is built under ``.NAME.new<pid>`` beside it and renamed into place complete. ``--force``
  renames the old folder aside (``.NAME.old<pid>``), the new one in, and only then deletes the old:
  nothing is deleted before the new folder exists. What a killed writer leaves (an unlocked staging
  folder, ``.FILE.tmp<pid>`` files) is removed by the next writer.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from wallfollow.errors import WallfollowError
from wallfollow.version import __version__

MARKER_NAME = ".wallfollow-run"
LOCK_NAME = ".wallfollow-lock"
KINDS = ("run", "seeds", "reproduce", "sweep")  # a run directory; a --seeds run's root; the outputs
_TEMP_FILE = re.compile(r"^\..+\.tmp\d+$")  # atomic writers' temporary names: .NAME.tmp<pid>
_NOT_EMPTY = (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR)


def read_marker(folder: Path) -> dict[str, Any] | None:
    """The marker of a folder wallfollow made, or None (no marker, or not one of ours)."""
    try:
        data = json.loads((Path(folder) / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("kind") in KINDS else None


def write_marker(folder: Path, kind: str, by: str) -> None:
    """Mark ``folder`` as made by command ``by`` (atomically: a folder in use may be marked late)."""
    if kind not in KINDS:
        raise ValueError(f"unknown folder kind {kind!r}")
    text = json.dumps({"kind": kind, "by": by, "wallfollow": __version__}, indent=2)  # times: meta.json
    tmp = Path(folder) / f"{MARKER_NAME}.tmp{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, Path(folder) / MARKER_NAME)
    finally:
        tmp.unlink(missing_ok=True)


class FolderLock:
    """This process's advisory lock on a folder (``flock`` on its ``.wallfollow-lock``)."""

    def __init__(self, folder: Path, fd: int) -> None:
        self.folder = Path(folder)
        self._fd = fd
        self.created = False  # claim_folder made the folder (release_claim removes it if still empty)

    @classmethod
    def take(cls, folder: Path, by: str) -> FolderLock:
        """Lock ``folder`` for command ``by``, or refuse naming the process that holds it."""
        folder = Path(folder)
        try:
            fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:  # a read-only or full disk: about the folder, not our lock file
            raise OSError(exc.errno, exc.strerror, str(folder)) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "pid unknown"
            os.close(fd)
            raise WallfollowError(
                f"is being written by another wallfollow process ({holder}); wait for it to end or stop it",
                str(folder),
            ) from None
        except BaseException:
            os.close(fd)
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, {by}\n".encode(), 0)
        return cls(folder, fd)

    @property
    def held(self) -> bool:
        return self._fd >= 0

    def release(self) -> None:
        """Unlock (idempotent); the lock file stays, emptied, for the next writer."""
        if self._fd >= 0:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            os.close(self._fd)
            self._fd = -1

    def __del__(self) -> None:
        self.release()


def refuse_special(path: Path) -> None:
    """Refuse to write or replace ``.``, a parent of the working directory, the home folder or ``/``."""
    real = Path(os.path.abspath(path))
    with contextlib.suppress(OSError):
        real = real.resolve()
    cwd = Path.cwd().resolve()
    why = ""
    if real == cwd or real in cwd.parents:
        why = "is the working directory or one of its parents"
    elif real == Path.home().resolve():
        why = "is the home folder"
    if why:
        raise WallfollowError(
            f"{why}; wallfollow writes only a folder of its own: name one inside it", str(path)
        )


def _refuse_existing(path: Path, force: bool) -> None:
    """``path`` exists and is not empty: refuse it unless ``force`` and it is a folder wallfollow made."""
    marker = read_marker(path)
    if not force and marker is not None:
        resume = "use --resume to continue it or " if marker["kind"] in ("run", "seeds") else ""
        raise WallfollowError(f"exists; {resume}use --force to replace it whole", str(path))
    if not force:
        raise WallfollowError("exists and is not a folder wallfollow made; choose another --out", str(path))
    if path.is_symlink() or not path.is_dir():
        kind = "a symbolic link" if path.is_symlink() else "a file"
        raise WallfollowError(
            f"is {kind}, not a folder wallfollow made; --force replaces only those", str(path)
        )
    if read_marker(path) is None:
        raise WallfollowError(
            f"is not a folder wallfollow made (no {MARKER_NAME}); --force replaces only those: remove it "
            "yourself or choose another --out",
            str(path),
        )


def remove_leftovers(path: Path) -> None:
    """Delete what killed writers of ``path`` left beside it: marked ``.NAME.new*`` / ``.NAME.old*``
    folders whose lock nobody holds."""
    path = Path(path)
    try:
        siblings = list(path.parent.glob(f".{_glob_escape(path.name)}.*"))
    except OSError:
        return
    for sibling in siblings:
        if not re.fullmatch(rf"\.{re.escape(path.name)}\.(new|old)\d+", sibling.name):
            continue
        if sibling.is_symlink() or not sibling.is_dir() or read_marker(sibling) is None:
            continue
        try:
            lock = FolderLock.take(sibling, "cleanup")
        except (WallfollowError, OSError):
            continue  # a live writer's
        lock.release()
        shutil.rmtree(sibling, ignore_errors=True)


def _glob_escape(name: str) -> str:
    return re.sub(r"([*?\[])", r"[\1]", name)


def remove_temp_files(folder: Path) -> list[Path]:
    """Delete the ``.NAME.tmp<pid>`` files a killed writer left anywhere under ``folder`` (call it only
    holding the folder's lock); returns what was removed."""
    removed = []
    for p in Path(folder).rglob(".*.tmp*"):
        if _TEMP_FILE.match(p.name) and p.is_file() and not p.is_symlink():
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


def claim_folder(path: Path, kind: str, by: str, legacy_files: Sequence[str] = ()) -> FolderLock:
    """Lock a folder that accumulates work (a sweep's output) for this process: created and marked
    ``kind`` if new or empty; an existing one must be marked ``kind`` (or hold one of ``legacy_files``:
    made by a wallfollow from before markers, and marked now). A killed writer's temp files are removed."""
    path = Path(path)
    refuse_special(path)
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise WallfollowError(
            f"is a {'symbolic link' if path.is_symlink() else 'file'}, not a folder", str(path)
        )
    existed = path.exists()
    path.mkdir(parents=True, exist_ok=True)
    marker = read_marker(path)
    if marker is not None and marker["kind"] != kind:
        raise WallfollowError(
            f"holds a wallfollow {marker['kind']}, not a {kind}; choose another --out", str(path)
        )
    legacy = any((path / name).exists() for name in legacy_files)
    if marker is None and not legacy and any(p.name != LOCK_NAME for p in path.iterdir()):
        raise WallfollowError(
            f"exists and is not a {kind} output wallfollow made; choose another --out", str(path)
        )
    lock = FolderLock.take(path, by)
    try:
        if marker is None:
            write_marker(path, kind, by)
        remove_temp_files(path)
    except BaseException:
        lock.release()
        raise
    lock.created = not existed
    return lock


def release_claim(lock: FolderLock) -> None:
    """Release a ``claim_folder`` lock; a folder the claim made that holds nothing else (the work failed
    before it wrote anything) is removed, so that a refused command leaves no trace."""
    only_ours = lock.created and {p.name for p in lock.folder.iterdir()} <= {MARKER_NAME, LOCK_NAME}
    if only_ours:
        shutil.rmtree(lock.folder, ignore_errors=True)
    lock.release()


def create_staged(
    path: Path, kind: str, by: str, force: bool, fill: Callable[[Path], None] | None = None
) -> FolderLock:
    """Create folder ``path`` complete, marked ``kind`` and locked by this process (the lock is returned).

    ``fill(staging)`` writes its contents under the temporary name (it may take hours: a reproduce). An
    existing empty folder is replaced; a non-empty one is refused unless ``force`` and marked, and then
    locked from the start (so that no other process writes it meanwhile), swapped out once the new one
    is complete, and deleted. On any failure the staging folder is removed and whatever was at ``path``
    is left as it was.
    """
    path = Path(path)
    refuse_special(path)
    old = None  # the lock of the folder to replace, held until it is swapped out
    if path.is_symlink() or (path.exists() and not _is_empty_dir(path)):
        _refuse_existing(path, force)
        old = FolderLock.take(path, by)  # refused while another process writes it
    try:
        return _build(path, kind, by, fill, old)
    finally:
        if old is not None:
            old.release()


def _build(
    path: Path, kind: str, by: str, fill: Callable[[Path], None] | None, old: FolderLock | None
) -> FolderLock:
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(path)
    staging = path.with_name(f".{path.name}.new{os.getpid()}")
    try:
        if staging.exists():
            shutil.rmtree(staging)
        staging.mkdir()
    except OSError as exc:  # about the folder asked for, not our temporary name
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    lock: FolderLock | None = None
    try:
        lock = FolderLock.take(staging, by)
        write_marker(staging, kind, by)
        if fill is not None:
            fill(staging)
        _place(staging, path, old is not None)
        lock.folder = path
        fsync_dir(path.parent)
        return lock
    except BaseException as exc:
        if lock is not None:
            lock.release()
        shutil.rmtree(staging, ignore_errors=True)
        name = getattr(exc, "filename", None)
        if isinstance(exc, OSError) and isinstance(name, str) and name.startswith(str(staging)):
            raise OSError(exc.errno, exc.strerror, str(path) + name[len(str(staging)) :]) from None
        raise


def _is_empty_dir(path: Path) -> bool:
    try:
        return path.is_dir() and not path.is_symlink() and not any(path.iterdir())
    except OSError:
        return False


def _place(staging: Path, path: Path, replacing: bool) -> None:
    """Rename ``staging`` to ``path``: onto nothing or an empty folder atomically; when ``replacing`` (the
    caller holds the old folder's lock), by renaming the old folder aside first and deleting it once the
    new one is in."""
    if not replacing:
        try:
            os.replace(staging, path)
            return
        except OSError as exc:
            if exc.errno not in _NOT_EMPTY:
                raise
        _refuse_existing(path, force=False)  # another writer made it while this one was building
    aside = path.with_name(f".{path.name}.old{os.getpid()}")
    os.rename(path, aside)
    try:
        os.rename(staging, path)
    except OSError:
        os.rename(aside, path)  # put the old folder back
        raise
    shutil.rmtree(aside, ignore_errors=True)  # a remnant is removed by the next writer


def fsync_dir(folder: Path) -> None:
    """Make a rename or a new file in ``folder`` durable (fsync of the folder itself)."""
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
