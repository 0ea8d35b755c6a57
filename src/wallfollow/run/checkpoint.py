"""``checkpoint.npz``: everything a run needs to continue bit-identically, validated on load, no pickle.

A checkpoint is taken at an episode boundary (traces are zero there, the task is reset by the next
episode, so Q, visit counts, the run's one Generator and the counters are the whole state). It holds:

====================  =========================================================================
``version``           format version, ``CHECKPOINT_VERSION``
``q``, ``visits``     the live Q table and visit counts (float64 / int64, (states, actions))
``rng_state``         the run Generator's ``bit_generator.state`` as JSON text (uint8 bytes)
``episodes_done``     episodes finished; the next one is ``episodes_done + 1``
``stage_index``       the stage of the next episode (``len(stages)`` once finished)
``epsilon``           epsilon of the next episode (0 once finished)
``states``            states (learning steps) so far, equal to ``visits.sum()``
``wall_s``            wall time spent so far [s] (metadata only, never read by learning)
``config_sha256``     SHA-256 of the resolved config's TOML: a checkpoint only resumes its own config
``episodes_csv``      the exact bytes of ``episodes.csv`` up to ``episodes_done`` (uint8)
``replay_stage``      the failure-replay stage whose start poses follow (-1: none yet)
``replay_starts``     those start poses (m, 3) float64 (``replay.py``); built once per stage
====================  =========================================================================

Writing order (``Checkpointer.save``): ``q/EPISODE.npz`` (at snapshots), then ``episodes.csv``, then
``checkpoint.npz``, each atomically (temporary name, flush, fsync, rename). Whatever instant a SIGKILL
lands on, the checkpoint on disk is complete and no newer than the other files; on resume
``episodes.csv`` is rewritten from the checkpoint's own copy (dropping rows of episodes that will be run
again) and later Q snapshots are rewritten with identical bytes, because the rerun is deterministic.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import Config
from wallfollow.config_io import to_toml
from wallfollow.errors import WallfollowError
from wallfollow.run.rundir import EPISODE_FIELDS, RunDir, episodes_csv_bytes, read_npz, save_npz

CHECKPOINT_VERSION = 2
_SCALARS = {
    "version": "iu", "episodes_done": "iu", "stage_index": "iu", "states": "iu", "epsilon": "f",
    "wall_s": "f", "replay_stage": "i",
}  # fmt: skip
_TEXTS = ("rng_state", "config_sha256", "episodes_csv")


@dataclass
class Checkpoint:
    """A run's state at an episode boundary."""

    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    rng_state: dict[str, Any]
    episodes_done: int
    stage_index: int
    epsilon: float
    states: int
    wall_s: float
    config_sha256: str
    episodes_csv: bytes
    replay_stage: int = -1
    replay_starts: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))

    def rows(self) -> list[dict[str, str]]:
        """The episode log's rows, as text."""
        return list(csv.DictReader(io.StringIO(self.episodes_csv.decode("utf-8"))))


def config_sha256(cfg: Config) -> str:
    return hashlib.sha256(to_toml(cfg).encode("utf-8")).hexdigest()


def position(cfg: Config, episodes_done: int) -> tuple[int, float]:
    """(stage index, epsilon) of the episode after ``episodes_done``, as the curriculum schedules it."""
    done = 0
    for i, stage in enumerate(cfg.stages):
        if episodes_done < done + stage.episodes:
            epsilon = stage.epsilon
            for _ in range(episodes_done - done):
                epsilon *= cfg.agent.epsilon_decay
            return i, epsilon
        done += stage.episodes
    return len(cfg.stages), 0.0


def save_checkpoint(path: Path, ck: Checkpoint) -> None:
    """``ck`` to ``path`` atomically."""
    save_npz(
        path,
        version=np.array(CHECKPOINT_VERSION, dtype=np.int64),
        q=ck.q,
        visits=ck.visits,
        rng_state=_text_array(json.dumps(ck.rng_state, sort_keys=True)),
        episodes_done=np.array(ck.episodes_done, dtype=np.int64),
        stage_index=np.array(ck.stage_index, dtype=np.int64),
        epsilon=np.array(ck.epsilon, dtype=np.float64),
        states=np.array(ck.states, dtype=np.int64),
        wall_s=np.array(ck.wall_s, dtype=np.float64),
        config_sha256=_text_array(ck.config_sha256),
        episodes_csv=np.frombuffer(ck.episodes_csv, dtype=np.uint8),
        replay_stage=np.array(ck.replay_stage, dtype=np.int64),
        replay_starts=np.asarray(ck.replay_starts, dtype=np.float64).reshape(-1, 3),
    )


def _text_array(text: str) -> NDArray[np.uint8]:
    return np.frombuffer(text.encode("utf-8"), dtype=np.uint8)


def load_checkpoint(path: Path, cfg: Config, n_states: int) -> Checkpoint:
    """Read and validate ``path`` against the run's config: version, shapes, dtypes, finite values,
    counters consistent with each other, with the config's curriculum and with the embedded episode log."""
    where = str(path)
    arrays = read_npz(path, "checkpoint")
    for key, kinds in _SCALARS.items():
        if key not in arrays or arrays[key].shape != () or arrays[key].dtype.kind not in kinds:
            raise WallfollowError(f"missing or malformed {key!r}; not a wallfollow checkpoint?", where)
    for key in _TEXTS:
        if key not in arrays or arrays[key].ndim != 1 or arrays[key].dtype != np.uint8:
            raise WallfollowError(f"missing or malformed {key!r}; not a wallfollow checkpoint?", where)
    version = int(arrays["version"])
    if version != CHECKPOINT_VERSION:
        raise WallfollowError(
            f"checkpoint format {version}, this wallfollow reads {CHECKPOINT_VERSION}", where
        )
    q, visits = arrays.get("q"), arrays.get("visits")
    shape = (n_states, cfg.actions.n_actions)
    if q is None or q.dtype != np.float64 or q.shape != shape:
        raise WallfollowError(f"'q' must be float64 {shape}", where)
    if not np.isfinite(q).all():
        raise WallfollowError("'q' has non-finite values", where)
    if visits is None or visits.dtype != np.int64 or visits.shape != q.shape or (visits < 0).any():
        raise WallfollowError(f"'visits' must be non-negative int64 {shape}", where)
    try:
        rng_state = json.loads(bytes(arrays["rng_state"]).decode("utf-8"))
        np.random.default_rng().bit_generator.state = rng_state  # the run's kind (PCG64) accepts it
        digest = bytes(arrays["config_sha256"]).decode("ascii")
        episodes_csv = bytes(arrays["episodes_csv"])
        rows = list(csv.DictReader(io.StringIO(episodes_csv.decode("utf-8"))))
    except (ValueError, TypeError, KeyError, csv.Error) as exc:
        raise WallfollowError(f"corrupt checkpoint: {exc}", where) from None
    replay = arrays.get("replay_starts")
    if replay is None or replay.dtype != np.float64 or replay.ndim != 2 or replay.shape[1] != 3:
        raise WallfollowError("'replay_starts' must be float64 (m, 3)", where)
    if not np.isfinite(replay).all():
        raise WallfollowError("'replay_starts' has non-finite values", where)
    ck = Checkpoint(
        q, visits, rng_state, int(arrays["episodes_done"]), int(arrays["stage_index"]),
        float(arrays["epsilon"]), int(arrays["states"]), float(arrays["wall_s"]), digest, episodes_csv,
        int(arrays["replay_stage"]), replay,
    )  # fmt: skip
    _check_against_config(ck, cfg, where)
    _check_rows(rows, ck, episodes_csv, where)
    return ck


def _check_against_config(ck: Checkpoint, cfg: Config, where: str) -> None:
    """The checkpoint is of this config, at a point of its curriculum, its counters consistent."""
    if ck.config_sha256 != config_sha256(cfg):
        raise WallfollowError("the checkpoint belongs to another config than this run's config.toml", where)
    total = sum(st.episodes for st in cfg.stages)
    if not 0 <= ck.episodes_done <= total:
        raise WallfollowError(f"episodes_done {ck.episodes_done} is outside 0..{total}", where)
    if (ck.stage_index, ck.epsilon) != position(cfg, ck.episodes_done):
        raise WallfollowError("stage_index / epsilon disagree with the config's curriculum", where)
    if ck.replay_stage != -1 and (
        ck.replay_stage != ck.stage_index
        or ck.replay_stage >= len(cfg.stages)
        or cfg.stages[ck.replay_stage].starts != "failure_replay"
    ):
        raise WallfollowError(f"replay_stage {ck.replay_stage} is not the next episode's replay stage", where)
    if ck.states != int(ck.visits.sum()) or not math.isfinite(ck.wall_s):
        raise WallfollowError(f"states {ck.states} disagrees with the visit counts", where)


def _check_rows(rows: list[dict[str, str]], ck: Checkpoint, text: bytes, where: str) -> None:
    header = text.split(b"\n", 1)[0].decode("utf-8")
    if header != ",".join(EPISODE_FIELDS):
        raise WallfollowError("the embedded episode log has the wrong columns", where)
    if len(rows) != ck.episodes_done:
        raise WallfollowError(f"{len(rows)} logged episodes but episodes_done is {ck.episodes_done}", where)
    try:
        numbers = [int(r["episode"]) for r in rows]
        steps = sum(int(r["steps"]) for r in rows)
        for r in rows:
            for name in EPISODE_FIELDS:
                if name not in ("stage", "episode", "steps", "end"):
                    float(r[name])
    except (ValueError, TypeError) as exc:
        raise WallfollowError(f"the embedded episode log is corrupt: {exc}", where) from None
    if numbers != list(range(1, ck.episodes_done + 1)) or steps != ck.states:
        raise WallfollowError("the embedded episode log disagrees with the counters", where)


def check_episodes_file(run: RunDir, ck: Checkpoint) -> None:
    """The run's ``episodes.csv``, if present, must start with the checkpoint's log (it may hold rows of
    episodes finished after the checkpoint, which a resume runs again)."""
    if not run.episodes_path.exists():
        return
    try:
        on_disk = run.episodes_path.read_bytes()
    except OSError as exc:
        raise WallfollowError(f"cannot read: {exc}", str(run.episodes_path)) from None
    if not on_disk.startswith(ck.episodes_csv):
        raise WallfollowError(
            f"does not match checkpoint.npz ({ck.episodes_done} episodes); was it edited?",
            str(run.episodes_path),
        )


class Checkpointer:
    """Decides when to checkpoint (every ``checkpoint_every_s`` of wall time, at every Q snapshot, on a
    stop request, at the end) and writes episodes.csv then checkpoint.npz; does nothing without a run."""

    def __init__(self, cfg: Config, run: RunDir | None, wall_s: float = 0.0) -> None:
        self.cfg, self.run = cfg, run
        self.digest = config_sha256(cfg) if run is not None else ""  # no run, nothing to write
        self.every_s = cfg.checkpoint_every_s
        self.wall_s0 = wall_s  # wall time of earlier processes of this run
        self.t0 = self.last = time.monotonic()

    def due(self) -> bool:
        return time.monotonic() - self.last >= self.every_s

    def save(
        self,
        q: NDArray[np.float64],
        visits: NDArray[np.int64],
        rng: np.random.Generator,
        rows: list[dict[str, Any]],
        states: int,
        replay: tuple[int, NDArray[np.float64]] = (-1, np.zeros((0, 3))),
    ) -> None:
        """Checkpoint after ``len(rows)`` episodes; ``replay`` = (stage, start poses) of the failure-replay
        stage in progress, if any."""
        if self.run is None:
            return
        done = len(rows)
        stage_index, epsilon = position(self.cfg, done)
        csv_bytes = episodes_csv_bytes(rows)
        self.run.write_episodes_bytes(csv_bytes)  # first: never older than the checkpoint
        ck = Checkpoint(
            q, visits, dict(rng.bit_generator.state), done, stage_index, epsilon, states, self.wall_s(),
            self.digest, csv_bytes, *(replay if replay[0] == stage_index else (-1, np.zeros((0, 3)))),
        )  # fmt: skip
        save_checkpoint(self.run.checkpoint_path, ck)
        self.last = time.monotonic()

    def wall_s(self) -> float:
        """Wall time of the whole run so far [s], over every process that worked on it."""
        return self.wall_s0 + time.monotonic() - self.t0
