"""What there is to use and what has been made: the built-in worlds, configs and sweep files, and the run
directories under a folder, each with a one-line description (``wallfollow list``)."""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from wallfollow.config import BUILTIN_CONFIGS
from wallfollow.config_io import builtin_config_path
from wallfollow.run.evaluations import saved_evaluations
from wallfollow.run.rundir import RunDir
from wallfollow.sim.maps import BUILTIN_WORLDS, builtin_world_path

KINDS = ("worlds", "configs", "sweeps", "runs")


@dataclass(frozen=True)
class Entry:
    """One built-in thing: its name (what the commands take), what it is, and its file."""

    name: str
    about: str
    path: Path


def _first_comment(path: Path) -> str:
    """The first ``#`` comment line of a file, without the ``#`` (and a world file's leading name)."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            text = line.lstrip("#").strip()
            head, sep, rest = text.partition(" - ")
            return rest if sep and head.endswith(".world") else text
    return ""


def builtin_sweeps_dir() -> Path:
    """The folder of the sweep files shipped in the package."""
    return Path(str(resources.files("wallfollow").joinpath("configs", "sweeps")))


def builtin_sweep_path(name: str) -> Path | None:
    """The shipped sweep file called ``name`` (its stem), or None."""
    path = builtin_sweeps_dir() / f"{name}.toml"
    return path if path.is_file() else None


def worlds() -> list[Entry]:
    return [Entry(n, _first_comment(builtin_world_path(n)), builtin_world_path(n)) for n in BUILTIN_WORLDS]


def configs() -> list[Entry]:
    return [Entry(n, _first_comment(builtin_config_path(n)), builtin_config_path(n)) for n in BUILTIN_CONFIGS]


def sweeps() -> list[Entry]:
    """The shipped sweep files, each described by the first sentence of its ``description``."""
    out = []
    for path in sorted(builtin_sweeps_dir().glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        about = str(data.get("description", "")).split(". ")[0].rstrip(".")
        out.append(Entry(path.stem, about, path))
    return out


def runs(root: Path) -> list[dict[str, Any]]:
    """Every run directory under ``root`` (``root`` itself included), in path order, as a dict of what
    its ``meta.json`` says (config, seed, episodes, finished, the wallfollow version that made it) and
    its saved evaluations."""
    root = Path(root)
    found = sorted(
        {p.parent for p in root.rglob("config.toml")}
        | ({root} if (root / "config.toml").is_file() else set())
    )
    out = []
    for path in found:
        run = RunDir(path)
        meta: dict[str, Any] = {}
        try:
            loaded = json.loads(run.meta_path.read_text(encoding="utf-8"))
            meta = loaded if isinstance(loaded, dict) else {}
        except (OSError, ValueError):
            pass  # a run without readable metadata is still listed
        status = "finished" if "finished" in meta else ("stopped" if run.checkpoint_path.exists() else "new")
        out.append({
            "run": str(path), "config": meta.get("config", "?"), "seed": meta.get("seed", "?"),
            "episodes": meta.get("episodes", 0), "status": status,
            "wallfollow": meta.get("wallfollow", "?"), "by": meta.get("by", "?"),
            "evaluations": [ev.npz_path.stem for ev in saved_evaluations(run)],
        })  # fmt: skip
    return out
