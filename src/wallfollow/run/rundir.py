"""The run directory: resolved config, metadata, episode log and Q snapshots, every file written atomically.

```
runs/NAME/
  config.toml     the resolved config, every default filled in
  meta.json       versions, seed, start/end time, throughput
  episodes.csv    one row per episode
  q/EPISODE.npz   Q and visit counts every `snapshot_every` episodes and at the end (no pickle)
  checkpoint.npz  everything needed to resume bit-identically (see ``checkpoint.py``)
  eval/           greedy evaluations: EPISODE-WORLD.json and .npz (see ``evaluations.py``)
```
A new run directory appears complete or not at all: it is built under a temporary sibling name with its
config and metadata, then renamed into place.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import Config, to_toml
from wallfollow.errors import WallfollowError

EPISODE_FIELDS = (
    "stage", "episode", "start_x_m", "start_y_m", "start_theta_rad", "steps", "sim_s", "return",
    "distance_m", "end", "epsilon",
)  # fmt: skip


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary name in the same folder, flush, fsync, rename into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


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


def load_q(path: Path) -> tuple[NDArray[np.float64], NDArray[np.int64] | None]:
    """Q (states, actions) and visit counts (or None) from an ``.npz``, validated; never unpickles."""
    try:
        with open(path, "rb") as f:
            signature = f.read(6)
    except FileNotFoundError:
        raise WallfollowError("Q file not found", str(path)) from None
    except OSError as exc:
        raise WallfollowError(f"cannot read Q file: {exc}", str(path)) from None
    if not signature.startswith((b"PK\x03\x04", b"\x93NUMPY")):  # numpy would guess "pickled data"
        raise WallfollowError("not an .npz archive (corrupt, or not a Q file)", str(path))
    try:
        loaded = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise WallfollowError("Q file not found", str(path)) from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise WallfollowError(f"cannot read Q file: {exc}", str(path)) from None
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise WallfollowError("not an .npz archive with an array 'q'", str(path))
    try:
        with loaded as data:
            if "q" not in data.files:
                raise WallfollowError("no array 'q' in the file", str(path))
            q = np.asarray(data["q"])
            visits = np.asarray(data["visits"]) if "visits" in data.files else None
    except WallfollowError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise WallfollowError(f"cannot read Q file: {exc}", str(path)) from None
    if q.ndim != 2 or q.shape[1] != 3 or q.shape[0] < 1 or q.dtype != np.float64:
        raise WallfollowError(f"Q must be a float64 array (states, 3), got {q.dtype} {q.shape}", str(path))
    if not np.isfinite(q).all():
        raise WallfollowError("Q has non-finite values", str(path))
    if visits is not None and (visits.shape != q.shape or visits.dtype.kind not in "iu"):
        raise WallfollowError(f"visits must be integers of Q's shape {q.shape}", str(path))
    return q, None if visits is None else visits.astype(np.int64)


class RunDir:
    """Paths and writers of one run's directory."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    @classmethod
    def create(
        cls, path: Path, force: bool = False, cfg: Config | None = None, meta: Mapping[str, Any] | None = None
    ) -> RunDir:
        """A new run directory, empty or holding ``cfg`` and ``meta``, renamed into place complete.

        Refuses an existing non-empty one unless ``force`` (then it is replaced)."""
        path = Path(path)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            if not force:
                raise WallfollowError(
                    "run directory exists; use --resume to continue it or --force to replace it", str(path)
                )
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()
        path.parent.mkdir(parents=True, exist_ok=True)
        staging = cls(path.with_name(f".{path.name}.new{os.getpid()}"))
        if staging.path.exists():
            shutil.rmtree(staging.path)
        staging.path.mkdir()
        if cfg is not None:
            staging.write_config(cfg)
        if meta is not None:
            staging.write_meta(meta)
        os.replace(staging.path, path)  # onto nothing or an empty folder: atomic
        _fsync_dir(path.parent)
        return cls(path)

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

    def final_q_path(self) -> Path:
        snaps = self.snapshots()
        if not snaps:
            raise WallfollowError("run has no Q snapshot (q/*.npz)", str(self.path))
        return snaps[-1][1]
