"""wallfollow's scans against real Stage 4.3 scans (../shared/stage/fixtures, read in place, never copied).

Stage 4.3 placed a Pioneer 3DX with a 181-beam SICK at 160 poses on each of two maps and two laser mounts
and logged its scans; the worlds it ran are beside the scans. Stage's ray walk steps whole cells and its
bitmap walls are up to a cell thicker on their +x/+y faces (the fixtures' README), so agreement within a
cell or two on most beams is the expectation, not bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wallfollow.sim.maps import laser_spec_for, load_map
from wallfollow.sim.world import World

FIXTURES = Path(__file__).resolve().parents[1].parent / "shared" / "stage" / "fixtures"
CASES = [(m, mount) for m in ("simple", "everything") for mount in ("A", "B")]
MEDIAN_MAX_M = 0.02
P95_MAX_M = 0.065
WITHIN_TWO_CELLS_MIN = 0.89


def _fixtures() -> Path:
    if not (FIXTURES / "stage43_scans.npz").is_file():
        pytest.skip(f"Stage 4.3 fixtures not found at {FIXTURES}")
    return FIXTURES


def stage_differences(name: str, mount: str) -> tuple[np.ndarray, float]:
    """|Stage - wallfollow| [m] of every beam at every pose, and the map's cell size [m]."""
    fixtures = _fixtures()
    with np.load(fixtures / "stage43_scans.npz") as data:
        poses = data[f"{name}_{mount}_poses"]
        stage_mount = data[f"{name}_{mount}_mount"]
        stage_ranges = data[f"{name}_{mount}_ranges"]
    loaded = load_map(fixtures / f"{name}_{mount}.world")
    (robot,) = loaded.spec.robots
    (laser_model,) = robot.lasers
    laser = laser_spec_for(laser_model)
    assert (laser.mount_x_m, laser.mount_y_m, laser.mount_yaw_deg) == pytest.approx(tuple(stage_mount))
    assert (laser.beams, laser.fov_deg, laser.max_range_m) == (181, 180.0, 8.0)
    world = World(loaded.grid, poses.shape[0], laser=laser, body_grid=loaded.body)
    world.set_poses(poses)
    return np.abs(stage_ranges - world.scan()), loaded.grid.resolution_m


@pytest.mark.parametrize(("name", "mount"), CASES)
def test_scans_agree_with_stage_43(name: str, mount: str) -> None:
    diff, res = stage_differences(name, mount)
    assert diff.shape == (160, 181)
    median, p95 = float(np.median(diff)), float(np.percentile(diff, 95))
    within = float(np.mean(diff <= 2 * res))
    numbers = f"{name} {mount}: median {median:.4f} m, p95 {p95:.4f} m, {within:.1%} within two cells"
    assert median <= MEDIAN_MAX_M, numbers
    assert p95 <= P95_MAX_M, numbers
    assert within >= WITHIN_TWO_CELLS_MIN, numbers
