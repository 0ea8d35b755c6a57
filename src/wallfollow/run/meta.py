"""A run's ``meta.json``: one writer for ``train``, ``reproduce`` and ``sweep``, so every run says the same.

``started`` is what a run knows when it begins (versions, config, seed, who made it, when); ``finished`` adds
what training measured. Callers add their own keys (a sweep's base and variant) as ``extra``.
"""

from __future__ import annotations

import datetime
import platform
from collections.abc import Sequence
from importlib import metadata
from typing import Any

from wallfollow.config import Config
from wallfollow.version import __version__


def now_utc() -> str:
    """The time now, ISO 8601 in UTC to the second."""
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def versions() -> dict[str, str]:
    """The versions that decide a run's numbers."""
    return {
        "wallfollow": __version__,
        "python": platform.python_version(),
        "numpy": metadata.version("numpy"),
        "numba": metadata.version("numba"),
    }


def started(cfg: Config, by: str, seeds: Sequence[int] = (), **extra: Any) -> dict[str, Any]:
    """Meta of a run about to train: ``by`` names the command (train, reproduce, sweep); ``seeds`` are the
    seeds trained in lockstep with it, when more than one."""
    meta: dict[str, Any] = {
        **versions(),
        "by": by,
        "config": cfg.name,
        "seed": cfg.seed,
        "started": now_utc(),
    }
    if len(seeds) > 1:
        meta["trained_with_seeds"] = list(seeds)
    meta.update(extra)
    return meta


def finished(
    meta: dict[str, Any], episodes: int, states: int, wall_s: float, sim_s: float, stopped: bool = False
) -> dict[str, Any]:
    """``meta`` with what training measured; ``finished`` (the time) only when it was not stopped."""
    out = {
        **meta,
        "episodes": episodes,
        "states": states,
        "wall_s": wall_s,
        "sim_s": sim_s,
        "states_per_s": states / max(wall_s, 1e-9),
        "realtime_factor": sim_s / max(wall_s, 1e-9),
    }
    if not stopped:
        out["finished"] = now_utc()
    return out
