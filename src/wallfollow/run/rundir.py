"""The run directory: resolved config, metadata, episode log and Q snapshots, every file written atomically.

```
runs/NAME/
  config.toml     the resolved config, every default filled in
  meta.json       versions, seed, start/end time, throughput
  episodes.csv    one row per episode
  q/EPISODE.npz   Q and visit counts every `snapshot_every` episodes and at the end (no pickle)
  q/policy.npz    with policy_snapshots > 1: the mean of the last policy_snapshots snapshots, the run's policy
  checkpoint.npz  everything needed to resume bit-identically (see ``checkpoint.py``)
  eval/           greedy evaluations: EPISODE-WORLD.json and .npz (see ``evaluations.py``)
```
A new run directory appears complete or not at all: it is built under a temporary sibling name with its
config, metadata and marker, then renamed into place, and it is locked by the one process writing it
(``folders.py``). Arrays are read from ``.npz`` files only after their headers say they fit the limits.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import MAX_ACTIONS, Config
from wallfollow.config_io import to_toml
from wallfollow.errors import WallfollowError
from wallfollow.run.folders import FolderLock, create_staged, fsync_dir, write_marker

EPISODE_FIELDS = (
    "stage", "episode", "start_x_m", "start_y_m", "start_theta_rad", "steps", "sim_s", "return",
    "distance_m", "end", "epsilon",
)  # fmt: skip
MAX_NPZ_ARRAY_BYTES = 256 * 2**20  # any one array read from an .npz (a Q table of 3^8 states is 157 kB)
MAX_NPZ_TOTAL_BYTES = 512 * 2**20  # all arrays of one .npz
MAX_NPZ_ARRAYS = 64


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary name in the same folder, flush, fsync, rename into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and exc.filename in (None, str(tmp)):  # name the file meant, not ours
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def save_npz(path: Path, **arrays: NDArray[Any]) -> None:
    """Arrays to an uncompressed ``.npz``, atomically."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    atomic_write_bytes(path, buf.getvalue())


def episodes_csv_bytes(rows: Iterable[Mapping[str, Any]]) -> bytes:
    """The episode log as CSV bytes (floats as repr, so values round-trip exactly)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=EPISODE_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buf.getvalue().encode("utf-8")


def read_npz(path: Path, what: str) -> dict[str, NDArray[Any]]:
    """Every array of an ``.npz``, each ``.npy`` header read (and checked against the limits) before
    its data, so that a file declaring a huge array fails at once instead of allocating; never unpickles.

    ``what`` names the file in errors ("Q file", "checkpoint")."""
    try:
        with open(path, "rb") as f:
            if f.read(4) != b"PK\x03\x04":  # numpy would guess "pickled data" for any other bytes
                raise WallfollowError(f"not an .npz archive (corrupt, or not a {what})", str(path))
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
            if len(members) > MAX_NPZ_ARRAYS:
                raise WallfollowError(
                    f"{len(members)} arrays, more than a {what} has ({MAX_NPZ_ARRAYS})", str(path)
                )
            sizes = {m.filename: _npy_bytes(archive, m, what, path) for m in members}
            if sum(sizes.values()) > MAX_NPZ_TOTAL_BYTES:
                raise WallfollowError(
                    f"declares {sum(sizes.values()):,} bytes of arrays, more than the limit of "
                    f"{MAX_NPZ_TOTAL_BYTES:,}; is it a {what}?",
                    str(path),
                )
            out = {}
            for m in members:
                with archive.open(m) as member:
                    out[m.filename[: -len(".npy")]] = np.lib.format.read_array(member, allow_pickle=False)
            return out
    except FileNotFoundError:
        raise WallfollowError(f"{what} not found", str(path)) from None
    except IsADirectoryError:
        raise WallfollowError(f"is a directory, not a {what}", str(path)) from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile) as exc:
        raise WallfollowError(f"cannot read {what}: {exc}", str(path)) from None


def _npy_bytes(archive: zipfile.ZipFile, member: zipfile.ZipInfo, what: str, path: Path) -> int:
    """Bytes of the array a member holds, from its header alone; refuses what is not a plain array."""
    if not member.filename.endswith(".npy"):
        raise WallfollowError(f"{member.filename!r} is not an array; not a {what}?", str(path))
    with archive.open(member) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise WallfollowError(
                f"array format {version} of {member.filename!r} is not supported", str(path)
            )
    if dtype.hasobject:
        raise WallfollowError(f"{member.filename!r} holds Python objects (pickle); refused", str(path))
    n_bytes = math.prod(int(d) for d in shape) * dtype.itemsize
    if n_bytes > MAX_NPZ_ARRAY_BYTES:
        raise WallfollowError(
            f"array {member.filename[:-4]!r} declares shape {tuple(shape)} ({n_bytes:,} bytes), more than "
            f"the limit of {MAX_NPZ_ARRAY_BYTES:,} bytes; is it a {what}?",
            str(path),
        )
    return n_bytes


def load_q(path: Path) -> tuple[NDArray[np.float64], NDArray[np.int64] | None]:
    """Q (states, actions) and visit counts (or None) from an ``.npz``, validated; never unpickles."""
    arrays = read_npz(path, "Q file")
    if "q" not in arrays:
        raise WallfollowError("no array 'q' in the file", str(path))
    q, visits = arrays["q"], arrays.get("visits")
    if q.ndim != 2 or not 3 <= q.shape[1] <= MAX_ACTIONS or q.shape[0] < 1 or q.dtype != np.float64:
        shape = f"(states, 3 to {MAX_ACTIONS} actions)"
        raise WallfollowError(f"Q must be a float64 array {shape}, got {q.dtype} {q.shape}", str(path))
    if not np.isfinite(q).all():
        raise WallfollowError("Q has non-finite values", str(path))
    if visits is not None and (visits.shape != q.shape or visits.dtype.kind not in "iu"):
        raise WallfollowError(f"visits must be integers of Q's shape {q.shape}", str(path))
    return q, None if visits is None else visits.astype(np.int64)


class RunDir:
    """Paths and writers of one run's directory."""

    def __init__(self, path: Path, lock: FolderLock | None = None) -> None:
        self.path = Path(path)
        self.lock = lock  # held while this process writes the directory

    @classmethod
    def create(
        cls, path: Path, force: bool = False, cfg: Config | None = None, meta: Mapping[str, Any] | None = None
    ) -> RunDir:
        """A new run directory, holding its marker and ``cfg`` and ``meta`` when given, renamed into place
        complete and locked by this process (``run.lock``).

        Refuses an existing non-empty one unless ``force`` and it is a folder wallfollow made (then the
        new one replaces it whole); see ``folders.create_staged``."""
        by = str(meta.get("by", "train")) if meta is not None else "train"
        lock = create_staged(Path(path), "run", by, force, lambda staging: cls.fill(staging, cfg, meta))
        return cls(path, lock)

    @classmethod
    def fill(cls, folder: Path, cfg: Config | None, meta: Mapping[str, Any] | None) -> None:
        """Write the config and meta of a run being built at ``folder`` (a staging folder)."""
        run = cls(folder)
        if cfg is not None:
            run.write_config(cfg)
        if meta is not None:
            run.write_meta(meta)

    @classmethod
    def make_inside(cls, folder: Path, by: str, cfg: Config, meta: Mapping[str, Any]) -> None:
        """A marked run directory ``folder`` inside a staging folder (one ``seed-N`` of a ``--seeds`` run)."""
        folder.mkdir()
        write_marker(folder, "run", by)
        cls.fill(folder, cfg, meta)

    def release(self) -> None:
        """Unlock the directory (done writing)."""
        if self.lock is not None:
            self.lock.release()

    @property
    def checkpoint_path(self) -> Path:
        return self.path / "checkpoint.npz"

    @property
    def config_path(self) -> Path:
        return self.path / "config.toml"

    @property
    def meta_path(self) -> Path:
        return self.path / "meta.json"

    @property
    def episodes_path(self) -> Path:
        return self.path / "episodes.csv"

    @property
    def q_dir(self) -> Path:
        return self.path / "q"

    def q_path(self, episode: int) -> Path:
        return self.q_dir / f"{episode:05d}.npz"

    def write_config(self, cfg: Config) -> None:
        atomic_write_text(self.config_path, to_toml(cfg))

    def write_meta(self, meta: Mapping[str, Any]) -> None:
        atomic_write_text(self.meta_path, json.dumps(meta, indent=2, sort_keys=True) + "\n")

    def write_episodes(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """The whole episode log (floats as repr, so values round-trip exactly)."""
        self.write_episodes_bytes(episodes_csv_bytes(rows))

    def write_episodes_bytes(self, data: bytes) -> None:
        atomic_write_bytes(self.episodes_path, data)

    def write_q(self, episode: int, q: NDArray[np.float64], visits: NDArray[np.int64]) -> Path:
        path = self.q_path(episode)
        save_npz(path, q=q, visits=visits, episode=np.array(episode))
        return path

    def snapshots(self) -> list[tuple[int, Path]]:
        """(episode, path) of every Q snapshot, in episode order."""
        out = []
        for p in sorted(self.q_dir.glob("*.npz")):
            if p.stem.isdigit():
                out.append((int(p.stem), p))
        return out

    @property
    def policy_path(self) -> Path:
        """``q/policy.npz``: the mean of the last ``policy_snapshots`` Q snapshots, when the config asks."""
        return self.q_dir / "policy.npz"

    def final_q_path(self) -> Path:
        """The run's greedy policy: ``q/policy.npz`` if training wrote one, else the last Q snapshot."""
        if self.policy_path.is_file():
            return self.policy_path
        snaps = self.snapshots()
        if not snaps:
            raise WallfollowError("run has no Q snapshot (q/*.npz)", str(self.path))
        return snaps[-1][1]
