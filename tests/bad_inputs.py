"""Every bad input tried for «Nothing lost, nothing unbounded», as data: a command line, what to set up
before it, and words its one-line error must hold. ``tests/test_bad_input.py`` runs each in process and
checks the contract (exit 2, one line, no traceback, every file that was there before byte-identical);
``tools/bad_input_table.py`` runs each in a fresh process and prints the table of messages and exit codes.

Arguments may hold ``{tmp}``, the case's own folder, which is also its working directory; ``HOME`` is
``{tmp}/home``.
"""

from __future__ import annotations

import functools
import io
import math
import shutil
import struct
import tempfile
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

import wallfollow
from wallfollow.app.env import WallFollowEnv, WallFollowVectorEnv
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run import runs
from wallfollow.run.folders import FolderLock, claim_folder, write_marker

TINY = ["stages.0.episodes=2", "stages.1.episodes=1", "stages.1.max_episode_s=10"]


@dataclass(frozen=True)
class Case:
    name: str
    argv: tuple[str, ...]
    words: str  # the one line must hold these
    setup: Callable[[Path], Any] | None = None  # may return something to keep alive (a lock) while it runs


def png_declaring(path: Path, width: int, height: int) -> Path:
    """A PNG whose header declares ``width`` x ``height`` grey pixels (a decompression bomb's shape)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
    )
    return path


def npz_declaring(path: Path, shape: tuple[int, ...], name: str = "q") -> Path:
    """An ``.npz`` whose array ``name`` declares ``shape`` (float64) but holds only a few bytes."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(f"{name}.npy", buf.getvalue() + b"\0" * 64)
    return path


def world_file(
    folder: Path, bitmap: str = "map.png", size: str = "8 6 1", resolution: str = "0.02", extra: str = ""
) -> Path:
    """``folder/w.world``: one floorplan of a walled 80 x 60 pixel room (or ``bitmap``)."""
    if not (folder / "map.png").exists():
        pixels = np.full((60, 80), 255, np.uint8)
        pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 0
        Image.fromarray(pixels, mode="L").save(folder / "map.png")
    world = folder / "w.world"
    text = f'resolution {resolution}\nfloorplan( bitmap "{bitmap}" size [{size}] )\n{extra}'
    world.write_text(text, encoding="utf-8")
    return world


@functools.cache
def _template_run() -> Path:
    """One tiny trained run per process, copied into each case that needs one."""
    out = Path(tempfile.mkdtemp(prefix="wallfollow-bad-inputs-")) / "run"
    runs.train_new(apply_overrides(load_config("paper"), TINY), out)
    return out


def a_run(tmp: Path) -> Path:
    shutil.copytree(_template_run(), tmp / "run")
    return tmp / "run"


def _held_run(tmp: Path) -> FolderLock:
    return FolderLock.take(a_run(tmp), "train")  # as a train still running would hold it


def _thesis(tmp: Path) -> None:
    (tmp / "thesis" / "chapters").mkdir(parents=True)
    (tmp / "thesis" / "chapters" / "one.tex").write_text("years of work\n", encoding="utf-8")


def _marked_cwd(tmp: Path) -> None:
    write_marker(tmp, "run", "train")  # even a folder wallfollow made, if it is the working directory
    (tmp / "notes.txt").write_text("keep\n", encoding="utf-8")


def _home(tmp: Path) -> None:
    (tmp / "home").mkdir(exist_ok=True)
    write_marker(tmp / "home", "run", "train")
    (tmp / "home" / "notes.txt").write_text("keep\n", encoding="utf-8")


def _a_file(tmp: Path) -> None:
    (tmp / "afile").write_text("keep\n", encoding="utf-8")


def _old_reproduce(tmp: Path) -> None:
    (tmp / "rep").mkdir()
    write_marker(tmp / "rep", "reproduce", "reproduce")
    (tmp / "rep" / "report.md").write_text("an older report\n", encoding="utf-8")


def _held_sweep(tmp: Path) -> FolderLock:
    return claim_folder(tmp / "sweep", "sweep", "sweep")  # as a sweep still running would hold it


SWEEP_FILE = str(Path(wallfollow.__file__).parent / "configs" / "sweeps" / "gamma_lambda.toml")


def _q_npz(tmp: Path) -> None:
    np.savez(tmp / "q.npz", q=np.zeros((81, 3)))


def _robot_outside(tmp: Path) -> None:
    world_file(tmp, extra='pioneer2dx( name "r0" pose [ 50 0 0 0 ] )\n')


def _nonsense_config(tmp: Path) -> None:
    (tmp / "c.toml").write_text("[laser]\nmax_range_m = 0.5\n", encoding="utf-8")


def _checkpoint_bomb(tmp: Path) -> None:
    npz_declaring(a_run(tmp) / "checkpoint.npz", (2**40,), name="episodes_csv")


def _q_bomb(tmp: Path) -> None:
    npz_declaring(tmp / "q.npz", (10**6, 10**6))


def _bitmap_bomb(tmp: Path) -> None:
    world_file(tmp, bitmap="bomb.png")
    png_declaring(tmp / "bomb.png", 20000, 20000)


def _huge_floor(tmp: Path) -> None:
    world_file(tmp, size="1e20 1e20 1")


def _huge_floor_1e9(tmp: Path) -> None:
    world_file(tmp, size="1e9 1e9 1")


def _tiny_cells(tmp: Path) -> None:
    world_file(tmp, resolution="1e-9")


def _large_floor(tmp: Path) -> None:
    world_file(tmp, size="1200 600 1")


def _train(*sets: str, out: str = "{tmp}/new") -> tuple[str, ...]:
    return ("train", *(a for s in [*TINY, *sets] for a in ("--set", s)), "--out", out, "--quiet")


CASES = [
    # --- run directories: nothing lost ---------------------------------------------------------------
    Case(
        "--out on a folder wallfollow did not make",
        _train(out="{tmp}/thesis"),
        "not a folder wallfollow made",
        _thesis,
    ),
    Case(
        "--force on a folder wallfollow did not make",
        (*_train(out="{tmp}/thesis"), "--force"),
        "not a folder wallfollow made",
        _thesis,
    ),
    Case("--out . --force", (*_train(out="."), "--force"), "is the working directory", _marked_cwd),
    Case(
        "--out .. --force", (*_train(out=".."), "--force"), "is the working directory or one of its parents"
    ),
    Case("--out ~ --force", (*_train(out="{tmp}/home"), "--force"), "is the home folder", _home),
    Case("--out on a file, --force", (*_train(out="{tmp}/afile"), "--force"), "is a file", _a_file),
    Case("--out on an existing run", _train(out="{tmp}/run"), "exists; use --resume", a_run),
    Case(
        "--force on a run another process writes",
        (*_train(out="{tmp}/run"), "--force"),
        "is being written by another wallfollow process (pid",
        _held_run,
    ),
    Case(
        "--resume a run another process writes",
        ("train", "--resume", "{tmp}/run"),
        "is being written by another wallfollow process (pid",
        _held_run,
    ),
    Case(
        "--resume a folder that is not a run",
        ("train", "--resume", "{tmp}/thesis"),
        "not a run directory",
        _thesis,
    ),
    Case(
        "--resume with --set",
        ("train", "--resume", "{tmp}/run", "--set", "agent.alpha=0.2"),
        "drop --set",
        a_run,
    ),
    Case(
        "reproduce --out an existing output",
        ("reproduce", "--out", "{tmp}/rep", "--quiet"),
        "exists; use --force to replace it whole",
        _old_reproduce,
    ),
    Case(
        "reproduce --force on a folder wallfollow did not make",
        ("reproduce", "--out", "{tmp}/thesis", "--force", "--quiet"),
        "not a folder wallfollow made",
        _thesis,
    ),
    Case(
        "sweep into a folder that is not a sweep's",
        ("sweep", SWEEP_FILE, "--out", "{tmp}/thesis", "--quiet"),
        "not a sweep output wallfollow made",
        _thesis,
    ),
    Case(
        "sweep on an output another sweep writes",
        ("sweep", SWEEP_FILE, "--out", "{tmp}/sweep", "--quiet"),
        "is being written by another wallfollow process (pid",
        _held_sweep,
    ),
    # --- limits: nothing unbounded -------------------------------------------------------------------
    Case(
        "a 20000 x 20000 bitmap",
        ("world", "{tmp}/w.world"),
        "more than the limit of 89,478,485 pixels",
        _bitmap_bomb,
    ),
    Case(
        "a floorplan size of 1e20 m",
        ("world", "{tmp}/w.world"),
        "size must be between 0 and the limit of 1e+12 m",
        _huge_floor,
    ),
    Case(
        "a floorplan size of 1e9 m",
        ("world", "{tmp}/w.world"),
        "more than the limit of 100,000,000",
        _huge_floor_1e9,
    ),
    Case("a world resolution of 1e-9 m", ("world", "{tmp}/w.world"), "cells", _tiny_cells),
    Case(
        "1200 x 600 m at Stage's 0.02 m",
        ("world", "{tmp}/w.world", "--json"),
        "at least 0.085 m",
        _large_floor,
    ),
    Case("--resolution 1e-9", ("world", "small_room", "--resolution", "1e-9"), "cells"),
    Case(
        "--resolution 0.3",
        ("world", "small_room", "--resolution", "0.3"),
        "--resolution: must be in (0, 0.25]",
    ),
    Case(
        "a Q file declaring 10^6 x 10^6",
        ("evaluate", "{tmp}/q.npz", "--world", "small_room"),
        "declares shape (1000000, 1000000)",
        _q_bomb,
    ),
    Case(
        "a checkpoint declaring 2^40 bytes",
        ("train", "--resume", "{tmp}/run"),
        "declares shape",
        _checkpoint_bomb,
    ),
    Case(
        "--seeds 0-1000000000000", (*_train(), "--seeds", "0-1000000000000"), "more than the limit of 100,000"
    ),
    Case("--seeds 0-10000 in lockstep", (*_train(), "--seeds", "0-10000"), "10,001 learners"),
    Case(
        "view --record --steps 100000000",
        ("view", "{tmp}/q.npz", "--world", "small_room", "--record", "{tmp}/x.gif", "--steps", "100000000"),
        "more than the limit of 20,000",
        _q_npz,
    ),
    Case(
        "view --record --max-s 1e9",
        ("view", "{tmp}/q.npz", "--world", "small_room", "--record", "{tmp}/x.gif", "--max-s", "1e9"),
        "at most 86400 s",
        _q_npz,
    ),
    Case(
        "evaluate --max-s inf",
        ("evaluate", "{tmp}/q.npz", "--world", "small_room", "--max-s", "inf"),
        "must be a positive number",
        _q_npz,
    ),
    Case(
        "evaluate 100000 episodes of a day",
        ("evaluate", "{tmp}/q.npz", "--world", "small_room", "--episodes", "100000", "--max-s", "86400"),
        "bytes of trajectories, more than the limit of 1,073,741,824",
        _q_npz,
    ),
    # --- legal but meaningless config ----------------------------------------------------------------
    Case("laser range below the band", _train("laser.max_range_m=0.9"), "laser.max_range_m: must reach past"),
    Case("laser range at the band's edge", _train("laser.max_range_m=1.0"), "laser.max_range_m"),
    Case("tolerance 0", _train("encoder.tolerance_m=0"), "encoder.tolerance_m: must be in (0, distance_m"),
    Case("tolerance = distance", _train("encoder.tolerance_m=0.75"), "encoder.tolerance_m"),
    Case("sonar transducer 16", _train("encoder.sonar=[6, 16]"), "encoder.sonar: transducers are 0-15"),
    Case(
        "sonar transducer twice",
        _train("encoder.sonar=[6, 6]"),
        "encoder.sonar: transducers must be distinct",
    ),
    Case("sonar of no transducer", _train("encoder.sonar=[]"), "encoder.sonar: name at least one"),
    Case(
        "sonar near below its range",
        _train("encoder.sonar=[6]", "encoder.sonar_near_m=0.05"),
        "encoder.sonar_near_m",
    ),
    Case(
        "sonar near without a sonar",
        _train("encoder.sonar_near_m=0.3"),
        "encoder.sonar_near_m: set encoder.sonar",
    ),
    Case(
        "sonar clear at its near threshold",
        _train("encoder.sonar=[6]", "encoder.sonar_clear_m=0.4"),
        "encoder.sonar_clear_m: must be in (0.4, 5] m: above encoder.sonar_near_m",
    ),
    Case(
        "sonar clear without a sonar",
        _train("encoder.sonar_clear_m=0.6"),
        "encoder.sonar_clear_m: set encoder.sonar",
    ),
    Case(
        "sonar with a noisy laser",
        _train("encoder.sonar=[6]", "laser.noise_std_m=0.01"),
        "encoder.sonar: the sonar",
    ),
    Case(
        "forward faster than the robot", _train("actions.forward_mps=100"), "actions.forward_mps: must be in"
    ),
    Case("turn faster than the robot", _train("actions.turn_degps=200"), "actions.turn_degps"),
    Case(
        "an extra action without its turn rate",
        _train("actions.extra_mps=[0.3]"),
        "actions.extra_degps: must be set together",
    ),
    Case(
        "an extra arc faster than the robot",
        _train("actions.extra_mps=[0.9]", "actions.extra_degps=[30]"),
        "actions.extra_mps.0: must be in",
    ),
    Case("a robot at 1e9 m/s", _train("robot.max_speed_mps=1e9"), "robot.max_speed_mps"),
    Case("a 10 s control cycle", _train("episode.cycle_s=10"), "episode.cycle_s: must be in [0.001, 1]"),
    Case("a 1 ns control cycle", _train("episode.cycle_s=1e-9"), "episode.cycle_s"),
    Case("100000 cycles per state", _train("episode.cycles_per_state=100000"), "episode.cycles_per_state"),
    Case("an episode shorter than a state", _train("stages.0.max_episode_s=0.01"), "stages.0.max_episode_s"),
    Case("an episode of 1e9 s", _train("stages.0.max_episode_s=1e9"), "stages.0.max_episode_s"),
    Case("lost wall after 0.01 s", _train("episode.lost_wall_s=0.01"), "episode.lost_wall_s"),
    Case("1e9 episodes", _train("stages.0.episodes=1000000000"), "more than the limit of 1,000,000"),
    Case("100000 replay probes", _train("stages.0.replay_probes=100000"), "stages.0.replay_probes"),
    Case("10^7 laser beams", _train("laser.beams=10000000"), "laser.beams"),
    Case("name ../../escape", _train("name='../../escape'"), "name: must be 1-64 letters"),
    Case("an empty name", _train("name=''"), "name: must be"),
    Case("a stage name with a slash", _train("stages.0.name='a/b'"), "stages.0.name"),
    Case("a stage resolution of 0", _train("stages.0.resolution_m=0"), "stages.0.resolution_m"),
    Case(
        "a config file with a nonsense laser",
        ("train", "--config", "{tmp}/c.toml", "--out", "{tmp}/new"),
        "c.toml: laser.max_range_m",
        _nonsense_config,
    ),
]


# Not an error but a warning: Stage allows a robot outside its map, and `world` says where it is.
WARNINGS = [
    Case(
        "a robot pose outside the map",
        ("world", "{tmp}/w.world"),
        "robot 'r0' at (50, 0) m is outside the map",
        _robot_outside,
    ),
]


def _env(**kwargs: Any) -> WallFollowEnv:
    env = WallFollowEnv(**kwargs)
    env.reset(seed=0)
    return env


def _vector(**kwargs: Any) -> WallFollowVectorEnv:
    env = WallFollowVectorEnv(**kwargs)
    env.reset(seed=0)
    return env


# The Gymnasium envs, from Python: each raises WallfollowError with the message in the table.
ENV_CASES: list[tuple[str, Callable[[], Any]]] = [
    ("env.step(1.5)", lambda: _env().step(1.5)),
    ("env.step(1.0)", lambda: _env().step(1.0)),
    ("env.step(nan)", lambda: _env().step(math.nan)),
    ("env.step('1')", lambda: _env().step("1")),
    ("env.step(None)", lambda: _env().step(None)),
    ("env.step(3)", lambda: _env().step(3)),
    ("WallFollowEnv().step(0) before reset", lambda: WallFollowEnv().step(0)),
    ("WallFollowEnv(max_episode_s=inf)", lambda: WallFollowEnv(max_episode_s=math.inf)),
    ("WallFollowEnv(config=42)", lambda: WallFollowEnv(config=42)),  # type: ignore[arg-type]
    ("WallFollowEnv(world=42)", lambda: WallFollowEnv(world=42)),  # type: ignore[arg-type]
    ("WallFollowEnv(encoder='x')", lambda: WallFollowEnv(encoder="x")),  # type: ignore[arg-type]
    ("env.reset(options={'pose': (1, 2)})", lambda: _env().reset(options={"pose": (1, 2)})),
    ("vector env step([0, 1.5])", lambda: _vector(num_envs=2).step([0, 1.5])),
    ("vector env step before reset", lambda: WallFollowVectorEnv(num_envs=2).step([0, 0])),
    ("WallFollowVectorEnv(num_envs=2.5)", lambda: WallFollowVectorEnv(num_envs=2.5)),  # type: ignore[arg-type]
    ("WallFollowVectorEnv(num_envs=10**9)", lambda: WallFollowVectorEnv(num_envs=10**9)),
]
