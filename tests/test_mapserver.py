"""ROS map_server maps: every mode, negate on and off, unknown cells, the origin's yaw, bad YAML; and a
policy that trains and evaluates on one."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from tests.conftest import assert_one_line_error
from wallfollow.agent.policy import GreedyPolicy
from wallfollow.app.cli import main
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.run.evaluate import evaluate_policy
from wallfollow.run.train import train
from wallfollow.sim.maps import load_map
from wallfollow.sim.mapserver import load_map_server

RES_M = 0.05
H, W = 80, 100  # 4 m x 5 m
MARGIN = 6  # unknown pixels outside the building


def _layout() -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(occupied, unknown) masks in image orientation (row 0 at the top): a walled room with a pillar."""
    occupied = np.zeros((H, W), dtype=np.bool_)
    unknown = np.zeros((H, W), dtype=np.bool_)
    unknown[:MARGIN, :] = unknown[-MARGIN:, :] = unknown[:, :MARGIN] = unknown[:, -MARGIN:] = True
    inner = (slice(MARGIN, H - MARGIN), slice(MARGIN, W - MARGIN))
    occupied[inner] = True
    occupied[MARGIN + 2 : H - MARGIN - 2, MARGIN + 2 : W - MARGIN - 2] = False  # 2-pixel walls
    occupied[36:44, 45:55] = True  # a pillar
    return occupied, unknown


def _pixels(mode: str, negate: bool) -> NDArray[np.uint8]:
    """The picture map_saver would write for the layout (map_saver's 0 / 254 / 205 shades)."""
    occupied, unknown = _layout()
    if mode == "raw":  # the value is the occupancy in percent, 255 unknown
        return np.where(occupied, 100, np.where(unknown, 255, 0)).astype(np.uint8)
    shade = np.where(occupied, 0, np.where(unknown, 205, 254)).astype(np.uint8)
    return (255 - shade).astype(np.uint8) if negate else shade


def _write_map(
    tmp_path: Path,
    mode: str = "trinary",
    negate: bool = False,
    origin: tuple[float, float, float] = (-2.5, -1.0, 0.0),
    extra: str = "",
    name: str = "map",
) -> Path:
    image = _pixels(mode, negate)
    suffix = "png" if mode == "scale" else "pgm"
    if mode == "scale":  # scale mode reads alpha: one transparent pixel inside the room is unknown
        alpha = np.full(image.shape, 255, dtype=np.uint8)
        alpha[20, 30] = 0
        Image.fromarray(np.stack([image, alpha], axis=2), mode="LA").save(tmp_path / f"{name}.{suffix}")
    else:
        Image.fromarray(image, mode="L").save(tmp_path / f"{name}.{suffix}")
    yaml_path = tmp_path / f"{name}.yaml"
    yaml_path.write_text(
        f"image: {name}.{suffix}\nresolution: {RES_M}\norigin: [{origin[0]}, {origin[1]}, {origin[2]}]\n"
        f"negate: {int(negate)}\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n{extra}",
        encoding="utf-8",
    )
    return yaml_path


@pytest.mark.parametrize("negate", [False, True])
@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
def test_each_mode_and_negate_loads_the_right_bounds_and_cells(
    tmp_path: Path, mode: str, negate: bool
) -> None:
    loaded = load_map(_write_map(tmp_path, mode, negate))
    grid = loaded.grid
    assert grid.resolution_m == RES_M
    assert grid.shape == (H, W)  # one cell a pixel
    assert grid.bounds_m == pytest.approx((-2.5, -1.0, -2.5 + W * RES_M, -1.0 + H * RES_M))
    occupied, unknown = _layout()
    expected = occupied | unknown  # unknown cells are obstacles by default
    if mode == "scale":
        expected = expected.copy()
        expected[20, 30] = True  # not opaque: unknown
    np.testing.assert_array_equal(grid.occupied, expected[::-1])  # row 0 of the grid is the lowest y
    assert loaded.body is grid and loaded.collisions
    assert any("unknown cells are obstacles" in n for n in loaded.notes)


def test_unknown_cells_can_be_free(tmp_path: Path) -> None:
    mapped = load_map_server(_write_map(tmp_path, extra="unknown_cells: free\n"))
    occupied, unknown = _layout()
    np.testing.assert_array_equal(mapped.grid.occupied, occupied[::-1])
    assert (mapped.occupied, mapped.unknown) == (int(occupied.sum()), int(unknown.sum()))
    assert mapped.free == H * W - mapped.occupied - mapped.unknown
    with pytest.raises(WallfollowError, match="unknown_cells"):
        load_map_server(_write_map(tmp_path, extra="unknown_cells: maybe\n", name="bad"))


def test_a_grey_between_the_thresholds_is_unknown(tmp_path: Path) -> None:
    image = np.array([[0, 127, 254], [166, 200, 205]], dtype=np.uint8)  # occupancy 1 .50 .004 / .35 .22 .196
    Image.fromarray(image, mode="L").save(tmp_path / "g.pgm")
    (tmp_path / "g.yaml").write_text(
        "image: g.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.4\nfree_thresh: 0.2\n"
        "unknown_cells: free\n",
        encoding="utf-8",
    )
    mapped = load_map_server(tmp_path / "g.yaml")
    np.testing.assert_array_equal(mapped.grid.occupied, [[False, False, False], [True, True, False]])
    assert (mapped.occupied, mapped.unknown, mapped.free) == (2, 2, 2)  # .35 and .22 are unknown


def test_origin_yaw_is_honoured(tmp_path: Path) -> None:
    quarter = load_map_server(_write_map(tmp_path, origin=(1.0, 2.0, math.pi / 2), name="q"))
    grid = quarter.grid
    assert grid.bounds_m == pytest.approx((1.0 - H * RES_M, 2.0, 1.0, 2.0 + W * RES_M), abs=1e-9)
    occupied, unknown = _layout()
    obstacle = occupied | unknown
    # The image's x axis now points along world +y; pixel (row r, col c) is at local (c + .5, H - r - .5) res.
    for r, c in [(40, 50), (MARGIN + 1, MARGIN + 1), (30, 20), (H - 1, W - 1)]:
        lx, ly = (c + 0.5) * RES_M, (H - r - 0.5) * RES_M
        ix, iy = grid.world_to_cell(np.array([1.0 - ly]), np.array([2.0 + lx]))
        assert grid.occupied[iy[0], ix[0]] == obstacle[r, c], (r, c)
    turned = load_map_server(_write_map(tmp_path, origin=(0.0, 0.0, math.radians(30.0)), name="t")).grid
    a = math.radians(30.0)
    lx, ly = 50 * RES_M, (H - 40) * RES_M  # the pillar's corner region
    ix, iy = turned.world_to_cell(
        np.array([lx * math.cos(a) - ly * math.sin(a)]), np.array([lx * math.sin(a) + ly * math.cos(a)])
    )
    assert turned.occupied[iy[0], ix[0]]
    assert any("turned" in n for n in load_map_server(tmp_path / "t.yaml").notes)


GOOD_KEYS = {
    "image": "map.pgm",
    "resolution": "0.05",
    "origin": "[0, 0, 0]",
    "negate": "0",
    "occupied_thresh": "0.65",
    "free_thresh": "0.2",
}
BAD_YAML: list[tuple[dict[str, str | None], str]] = [
    ({"image": None}, "image"),
    ({"resolution": None}, "resolution"),
    ({"resolution": "-1"}, "positive"),
    ({"origin": "[0, 0]"}, "origin"),
    ({"negate": None}, "negate"),
    ({"occupied_thresh": "0.1"}, "thresh"),
    ({"mode": "fancy"}, "mode"),
    ({"image": "nowhere.pgm"}, "not found"),
]


def _yaml(changes: dict[str, str | None]) -> str:
    keys = {**GOOD_KEYS, **changes}
    return "".join(f"{k}: {v}\n" for k, v in keys.items() if v is not None)


@pytest.mark.parametrize(
    ("text", "words"),
    [(_yaml(changes), words) for changes, words in BAD_YAML]
    + [("- just\n- a list\n", "mapping"), ("image: [unclosed\n", "YAML")],
)
def test_bad_yaml_is_one_error_naming_the_file(tmp_path: Path, text: str, words: str) -> None:
    Image.fromarray(np.zeros((4, 4), dtype=np.uint8), mode="L").save(tmp_path / "map.pgm")
    (tmp_path / "bad.yaml").write_text(text, encoding="utf-8")
    with pytest.raises(WallfollowError) as info:
        load_map(tmp_path / "bad.yaml")
    assert words in info.value.message
    assert str(tmp_path / "bad.yaml") in (info.value.where or "")


def test_world_command_describes_a_map_server_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write_map(tmp_path)
    assert main(["world", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["grid_shape"] == [H, W] and info["resolution_m"] == pytest.approx(RES_M)
    assert info["bounds_m"] == pytest.approx([-2.5, -1.0, 2.5, 3.0])
    assert info["robots"] == [] and info["models"] == {} and info["warnings"] == []
    assert info["start_poses"] > 100
    assert main(["world", str(tmp_path / "missing.yaml")]) == 2
    assert_one_line_error(2, capsys.readouterr().err, "missing.yaml")


def test_a_policy_trains_and_evaluates_on_a_map_server_map(tmp_path: Path) -> None:
    path = str(_write_map(tmp_path))
    cfg = apply_overrides(
        load_config("paper"),
        [
            f"stages.0.world={path}",
            "stages.0.episodes=4",
            "stages.0.max_episode_s=20",
            f"stages.1.world={path}",
            "stages.1.episodes=1",
            "stages.1.max_episode_s=20",
        ],
    )
    result = train(cfg)
    assert len(result.episodes) == 5 and result.states > 0
    assert np.abs(result.q).sum() > 0.0  # it learned something
    rollouts = evaluate_policy(cfg, GreedyPolicy(result.q), path, episodes=2, max_s=20.0)
    assert len(rollouts) == 2
    grid = load_map(path).grid
    for r in rollouts:
        assert r.sim_s > 0.0
        assert grid.is_free(r.poses[:, 0], r.poses[:, 1]).all()  # it stayed inside the mapped room
