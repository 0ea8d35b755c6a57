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
    ACTION_ON,
    BODY,
    CLASS_COLOURS,
    FRAME_BLOCK_PX,
    PANEL_PX,
    REGION_COLOURS,
    TEXT,
    WEDGE,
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
    map_h = round(800 * sy / sx)
    assert first.shape[1:] == (800, 3)
    assert map_h + PANEL_PX <= first.shape[0] < map_h + PANEL_PX + FRAME_BLOCK_PX
    assert first.shape[0] % FRAME_BLOCK_PX == 0  # an MP4 encoder need not resize it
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
    map_h = env.renderer.map_h
    beam_px = [int((with_beams[:map_h] == colour).all(axis=2).sum()) for colour in REGION_COLOURS]
    assert all(n > 0 for n in beam_px)
    env.show_beams = False
    without = env.render()
    assert without is not None
    # without beams, only the four small class labels keep a region's colour (as their frames)
    after = [int((without[:map_h] == colour).all(axis=2).sum()) for colour in REGION_COLOURS]
    assert all(a < b for a, b in zip(after, beam_px, strict=True))
    assert all(0 < a < 300 for a in after)  # a frame of about 44 x 19 px around each label


def test_the_panel_shows_each_regions_class_the_state_action_reward_and_q_row() -> None:
    env = WallFollowEnv(render_mode="rgb_array")
    env.reset(seed=2)
    env.step(FORWARD)
    r = env.renderer
    classes = env.task.encoder.decode(env.task.state)
    q_row = np.array([0.5, -1.0, 2.0])
    img = env.frame(q_row)
    top = r.map_h + 6
    for i, cls in enumerate(classes):  # a box per region: its colour framing its class's
        assert tuple(img[top + 1, 6 + i * 54 + 25].tolist()) == REGION_COLOURS[i]
        assert tuple(img[top + 20, 6 + i * 54 + 40].tolist()) == CLASS_COLOURS[cls]
    panel = img[r.map_h :]
    assert (panel == ACTION_ON).all(axis=2).any()  # the last action lit, the greedy Q value lit
    assert (panel == TEXT).all(axis=2).sum() > 1500  # labels, the state, the Q row and the legend
    env.show_beams = False
    plain = env.frame(q_row)
    for cls in classes:  # each region's wedge labelled with its class on the map
        assert (plain[: r.map_h] == CLASS_COLOURS[cls]).all(axis=2).sum() >= 100
    assert (plain[: r.map_h] == WEDGE).all(axis=2).sum() > 50  # the regions' bounds and the band's arcs


def test_the_q_row_is_written_only_when_given() -> None:
    env = WallFollowEnv(render_mode="rgb_array")
    env.reset(seed=3)
    r = env.renderer
    rows = slice(r.map_h + 40, r.map_h + 58)
    without, with_q = env.frame()[rows], env.frame(np.array([1.0, 0.0, 0.0]))[rows]
    assert not (without == TEXT).all(axis=2).any()
    assert (with_q == TEXT).all(axis=2).any() and (with_q == ACTION_ON).all(axis=2).any()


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
