"""Frames: shape, that they follow the robot, the drawing helpers, and the human mode on a dummy display."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import wallfollow  # noqa: F401  registers the env
from wallfollow.app.env import WallFollowEnv
from wallfollow.app.envs import ENV_ID
from wallfollow.app.render import (
    BODY,
    CLASS_COLOURS,
    REGION_COLOURS,
    STRIP_PX,
    draw_polyline,
    fill_polygon,
    palette_rgb,
    to_palette,
)
from wallfollow.task.reward import FORWARD


def test_rgb_array_frames_have_the_map_shape_and_follow_the_robot() -> None:
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert isinstance(first, np.ndarray) and first.dtype == np.uint8
    grid = env.unwrapped.task.world.grid  # type: ignore[attr-defined]
    sx, sy = grid.size_m
    assert first.shape == (round(800 * sy / sx) + STRIP_PX, 800, 3)
    assert (first == BODY).all(axis=2).sum() > 100  # the footprint is drawn
    for _ in range(4):
        env.step(FORWARD)
    moved = env.render()
    assert isinstance(moved, np.ndarray) and moved.shape == first.shape
    assert (moved != first).any(axis=2).sum() > 200
    body_a, body_b = np.argwhere((first == BODY).all(axis=2)), np.argwhere((moved == BODY).all(axis=2))
    assert np.hypot(*(body_a.mean(axis=0) - body_b.mean(axis=0))) > 5  # the footprint moved (px)


def test_beams_are_coloured_by_region_and_can_be_hidden() -> None:
    env = WallFollowEnv(render_mode="rgb_array")
    env.reset(seed=1)
    with_beams = env.render()
    assert with_beams is not None
    for colour in REGION_COLOURS:
        assert (with_beams[:-STRIP_PX] == colour).all(axis=2).any()
    env.show_beams = False
    without = env.render()
    assert without is not None
    assert not any((without[:-STRIP_PX] == c).all(axis=2).any() for c in REGION_COLOURS)


def test_the_strip_shows_each_regions_class() -> None:
    env = WallFollowEnv(render_mode="rgb_array")
    env.reset(seed=2)
    img = env.render()
    assert img is not None
    strip = img[-STRIP_PX:]
    for i, cls in enumerate(env.task.encoder.decode(env.task.state)):
        box = strip[STRIP_PX // 2, 6 + i * 34 + 15]
        assert tuple(box.tolist()) == CLASS_COLOURS[cls]


def test_fill_polygon_fills_a_square_and_polyline_reaches_its_ends() -> None:
    img = np.zeros((20, 20, 3), dtype=np.uint8)
    fill_polygon(img, np.array([5.0, 15.0, 15.0, 5.0]), np.array([5.0, 5.0, 15.0, 15.0]), (255, 0, 0))
    filled = (img == (255, 0, 0)).all(axis=2)
    assert filled.sum() == 100 and filled[5:15, 5:15].all()
    img[:] = 0
    draw_polyline(img, np.array([-5.0, 10.0, 30.0]), np.array([2.0, 10.0, 10.0]), (0, 255, 0))
    assert img[10, 10, 1] == 255 and img[10, 19, 1] == 255  # clipped, no error


def test_render_without_a_mode_warns_and_returns_none() -> None:
    env = WallFollowEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_opens_a_window_on_a_dummy_display(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    env = WallFollowEnv(render_mode="human")
    env.metadata = {**env.metadata, "render_fps": 1000}  # do not wait in tests
    env.reset(seed=0)
    env.step(FORWARD)
    assert env._window is not None
    assert env._window.get_size() == (800, env.renderer.height_px)
    env.close()
    assert env._window is None
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"


def test_frames_map_exactly_onto_the_palette() -> None:
    env = WallFollowEnv(render_mode="rgb_array")
    env.reset(seed=4)
    env.step(FORWARD)
    img = env.render()
    assert img is not None
    idx = to_palette(img)
    assert idx is not None
    np.testing.assert_array_equal(palette_rgb()[idx], img)
    img[0, 0] = (1, 2, 3)
    assert to_palette(img) is None
