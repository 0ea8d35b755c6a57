"""``wallfollow view``: keys, the live window on a dummy display, headless GIF recording, missing extras."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.app.render import PANEL_PX
from wallfollow.config_io import load_config
from wallfollow.optional import choose_sdl_video_driver

pygame = pytest.importorskip("pygame")
from wallfollow.app.viewer import SPEEDS, Viewer, record, run_window  # noqa: E402


@pytest.fixture(autouse=True)
def _dummy_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


@pytest.fixture
def q_npz(tmp_path: Path) -> Path:
    q = np.zeros((81, 3))
    q[:, 0] = 1.0  # always forward: drives into a wall, so episodes end
    path = tmp_path / "q.npz"
    np.savez(path, q=q)
    return path


def _viewer(seed: int = 0) -> Viewer:
    q = np.zeros((81, 3))
    q[:, 0] = 1.0
    return Viewer(load_config("paper"), q, "small_room", seed, max_s=30.0)


def test_keys_pause_step_speed_beams_restart_quit() -> None:
    v = _viewer()
    start = v.env.task.pose.copy()
    assert v.handle_key("n") and v.total_steps == 0  # single-step only while paused
    v.handle_key("space")
    assert v.paused
    v.handle_key("n")
    v.handle_key("right")
    assert v.total_steps == 2
    assert not np.array_equal(v.env.task.pose, start)
    v.handle_key("r")
    np.testing.assert_array_equal(v.env.task.pose, start)
    speed = v.speed
    v.handle_key("+")
    assert v.speed == 2 * speed
    v.handle_key("-")
    v.handle_key("-")
    assert v.speed == speed / 2
    for _ in range(20):
        v.handle_key("-")
    assert v.speed == SPEEDS[0]
    v.handle_key("b")
    assert not v.env.show_beams
    assert "PAUSED" in v.caption()
    assert v.handle_key("q") is False and v.handle_key("escape") is False


def test_episodes_follow_one_another() -> None:
    v = _viewer()
    for _ in range(200):
        v.advance()
        if v.episode:
            break
    assert v.episode == 1 and v.last_end == "stall"
    assert v.env.task.steps == 0  # a new episode began


def test_window_runs_on_a_dummy_display_and_reacts_to_keys(monkeypatch: pytest.MonkeyPatch) -> None:
    v = _viewer()
    v.speed_index = len(SPEEDS) - 1
    script: list[list[Any]] = [
        [pygame.event.Event(pygame.KEYDOWN, key=pygame.K_b)],
        [],
        [pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE)],
        [pygame.event.Event(pygame.KEYDOWN, key=pygame.K_n)],
        [pygame.event.Event(pygame.KEYDOWN, key=pygame.K_q)],
    ]
    monkeypatch.setattr(pygame.event, "get", lambda: script.pop(0) if script else [])
    steps = run_window(v)
    assert steps == 3  # two running frames, then paused, one single step, then quit
    assert not v.env.show_beams and v.paused


def test_window_stops_after_max_steps() -> None:
    v = _viewer()
    v.speed_index = len(SPEEDS) - 1
    assert run_window(v, max_steps=4) == 4


def test_record_writes_a_playable_gif(
    tmp_path: Path, q_npz: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "clip.gif"
    code = main(["view", str(q_npz), "--world", "small_room", "--record", str(out), "--steps", "12"])
    assert code == 0, capsys.readouterr().err
    assert "13 frames" in capsys.readouterr().out
    with Image.open(out) as gif:
        assert gif.format == "GIF" and getattr(gif, "n_frames", 1) == 13
        assert gif.size[0] == 800 and gif.size[1] > PANEL_PX
        assert gif.info.get("duration") == 250  # real time: one state per 0.25 s
        first = np.asarray(gif.convert("RGB"))
        gif.seek(12)
        last = np.asarray(gif.convert("RGB"))
    assert (first != last).any()


def test_cli_view_opens_the_window_headless(q_npz: Path) -> None:
    assert main(["view", str(q_npz), "--world", "small_room", "--steps", "2"]) == 0


def test_record_rejects_other_formats(
    tmp_path: Path, q_npz: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["view", str(q_npz), "--world", "small_room", "--record", str(tmp_path / "a.avi")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err


def test_record_direct_counts_frames(tmp_path: Path) -> None:
    assert record(_viewer(), tmp_path / "x.gif", 3) == 4


@pytest.mark.parametrize(
    ("blocked", "argv_extra"),
    [(("pygame",), []), (("imageio", "imageio.v2"), ["--record", "OUT.mp4"])],
)
def test_missing_extra_says_what_to_install(
    blocked: tuple[str, ...],
    argv_extra: list[str],
    q_npz: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for name in blocked:
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
    extra = [str(tmp_path / a) if a.endswith(".mp4") else a for a in argv_extra]
    assert main(["view", str(q_npz), "--world", "small_room", "--steps", "1", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'wallfollow[viewer]'" in err


def test_view_help_explains_the_keys_and_the_panel(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", "--help"]) == 0
    out = capsys.readouterr().out
    for key in ("space", "n, right", "+ / -", "b ", "r ", "q, escape"):
        assert f"  {key}" in out, key
    assert "L LOW" in out and "Q row" in out and "legend" in out


def _env_without_display(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    return {**env, **extra}


def test_no_display_is_one_line_not_an_invisible_window_nor_sdl_noise(q_npz: Path) -> None:
    """Without a display, `view` says so in one line (SDL would otherwise probe Wayland, print
    'XDG_RUNTIME_DIR is invalid' and run a window nobody sees)."""
    argv = [sys.executable, "-m", "wallfollow.app.cli", "view", str(q_npz), "--world", "small_room"]
    proc = subprocess.run([*argv, "--steps", "2"], capture_output=True, text=True, timeout=120,
                          env=_env_without_display())  # fmt: skip
    assert_one_line_error(proc.returncode, proc.stderr, "DISPLAY")
    assert "--record" in proc.stderr and "XDG_RUNTIME_DIR" not in proc.stderr


def test_mp4_frames_need_no_resize(tmp_path: Path, q_npz: Path) -> None:
    """Frames are a multiple of 16 px high, so imageio's ffmpeg writer neither resizes nor warns."""
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "clip.mp4"
    argv = [sys.executable, "-m", "wallfollow.app.cli", "view", str(q_npz), "--world", "office"]
    proc = subprocess.run([*argv, "--record", str(out), "--steps", "4"], capture_output=True, text=True,
                          timeout=120, env=_env_without_display())  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert out.stat().st_size > 1000


def test_sdl_video_driver_is_chosen_from_the_session(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":5")
    choose_sdl_video_driver("the viewer")
    assert os.environ["SDL_VIDEODRIVER"] == "x11"  # X11 only: SDL need not probe for Wayland
    monkeypatch.delenv("SDL_VIDEODRIVER")
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    choose_sdl_video_driver("the viewer")
    assert "SDL_VIDEODRIVER" not in os.environ  # a Wayland session: SDL chooses
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.delenv("WAYLAND_DISPLAY")
    monkeypatch.delenv("DISPLAY")
    choose_sdl_video_driver("the viewer")  # the user's choice stands, display or not
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"
