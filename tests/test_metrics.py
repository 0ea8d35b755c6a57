"""Each evaluation metric on hand-made trajectories with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wallfollow.run.evaluate import Rollout, load_trajectories, save_rollouts
from wallfollow.run.metrics import (
    OFFICE_TOP_ROOMS,
    clean_follower,
    coverage,
    door_crossings,
    extra_metrics,
    rollout_metrics,
    turn_switches,
    wall_line_points,
)
from wallfollow.task.reward import FORWARD
from wallfollow.task.reward import LEFT as TURN_LEFT
from wallfollow.task.reward import RIGHT as TURN_RIGHT

GOOD_STATE = 1 + 3 * 2 + 9 * 2 + 27 * 1  # R1 GOOD, R2 HIGH, R3 HIGH, R4 (the reward region) GOOD
STATE_S = 0.25


def hand_rollout(xy: np.ndarray, actions: list[int], end: str = "time", good: bool = True) -> Rollout:
    """A rollout through the points ``xy`` (n + 1, 2) with ``actions`` (n)."""
    poses = np.column_stack([xy, np.zeros(len(xy))])
    n = len(actions)
    states = np.full(n + 1, GOOD_STATE, dtype=np.int64)
    dist = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    return Rollout(
        poses, states, np.asarray(actions, dtype=np.int64), np.zeros(n), end, n * STATE_S, dist,
        np.full(n, good), np.zeros(n + 1, dtype=bool), STATE_S,
    )  # fmt: skip


def straight_run(x0: float = 0.0, metres: float = 7.5, y: float = 0.75) -> Rollout:
    """Forward at 0.3 m/s along a wall at y = 0, 0.75 m from it: 0.075 m per state."""
    n = round(metres / 0.075)
    xy = np.column_stack([x0 + 0.075 * np.arange(n + 1), np.full(n + 1, y)])
    return hand_rollout(xy, [FORWARD] * n)


def test_straight_run_along_a_wall_is_all_in_band_and_never_oscillates() -> None:
    q = np.ones((81, 3))
    m = rollout_metrics([straight_run()], q)
    assert m["time_in_band"] == 1.0
    assert m["oscillation_per_m"] == 0.0
    assert m["stalls"] == 0 and m["stalls_per_100m"] == 0.0
    assert m["distance_m"] == pytest.approx(7.5)
    assert m["mean_speed_mps"] == pytest.approx(0.3)
    assert m["mean_survival_s"] == pytest.approx(25.0)
    assert m["states_visited"] == 1
    assert m["zero_q_share"] == 0.0
    assert math.isnan(m["coverage"])  # no wall line given


def test_zig_zag_counts_its_left_right_switches() -> None:
    actions = [
        TURN_LEFT,
        TURN_RIGHT,
        TURN_LEFT,
        TURN_RIGHT,
        FORWARD,
        TURN_LEFT,
        FORWARD,
        TURN_LEFT,
        TURN_RIGHT,
    ]
    assert turn_switches(np.asarray(actions)) == 5  # turns L R L R L L R: 3 + 1 + 0 + 1
    xy = np.column_stack([0.1 * np.arange(len(actions) + 1), 0.75 + 0.02 * (np.arange(len(actions) + 1) % 2)])
    r = hand_rollout(xy, actions)
    m = rollout_metrics([r], np.ones((81, 3)))
    assert m["oscillation_per_m"] == pytest.approx(5 / r.distance_m)


def test_stalls_per_100m_and_survival() -> None:
    a, b = straight_run(metres=45.0), straight_run(metres=15.0)  # 150 s and 50 s
    b.end = "stall"
    m = rollout_metrics([a, b], np.ones((81, 3)))
    assert m["stalls"] == 1
    assert m["stalls_per_100m"] == pytest.approx(100.0 / 60.0)  # one stall in 60 m
    assert m["mean_survival_s"] == pytest.approx(100.0)


def test_survival_stops_where_the_wall_was_lost() -> None:
    r = straight_run(metres=7.5)  # 100 states, 25 s
    r.end = "lost_wall"
    r.reward_region_high[-21:] = True  # the final 20 steps (5 s) read HIGH
    assert r.survival_s == pytest.approx(20.0)
    assert rollout_metrics([r], np.ones((81, 3)))["mean_survival_s"] == pytest.approx(20.0)


def test_time_in_band_pools_states() -> None:
    good, bad = straight_run(metres=7.5), straight_run(metres=2.5)
    bad.reward_region_good[:] = False
    assert rollout_metrics([good, bad], np.ones((81, 3)))["time_in_band"] == pytest.approx(100 / 133)


def test_zero_q_share_counts_visits_to_all_zero_rows() -> None:
    r = straight_run(metres=0.75)  # 10 steps, 11 states
    r.states[:5] = 0  # state 0 has an all-zero row; GOOD_STATE does not
    q = np.ones((81, 3))
    q[0] = 0.0
    m = rollout_metrics([r], q)
    assert m["zero_q_share"] == pytest.approx(5 / 11)
    assert m["states_visited"] == 2


def wall_grid() -> tuple[np.ndarray, float, tuple[float, float]]:
    """5 m x 3 m at 0.02 m with one wall along the bottom (y < 0.2 m)."""
    occ = np.zeros((150, 250), dtype=bool)
    occ[:10] = True
    return occ, 0.02, (0.0, 0.0)


def test_wall_line_is_the_line_at_the_follow_distance() -> None:
    line = wall_line_points(*wall_grid(), distance_m=0.75)
    assert line.shape[0] > 40
    assert np.allclose(line[:, 1], 0.95, atol=0.03)
    assert line[:, 0].min() < 0.1 and line[:, 0].max() > 4.9


def test_coverage_of_half_the_wall() -> None:
    line = wall_line_points(*wall_grid(), distance_m=0.75)
    full = straight_run(x0=0.0, metres=4.95, y=0.95)
    assert coverage([full], line) == pytest.approx(1.0)
    half = straight_run(x0=0.0, metres=2.25, y=0.95)
    assert coverage([half], line) == pytest.approx((2.25 + 0.3) / 5.0, abs=0.04)
    far = straight_run(x0=0.0, metres=4.95, y=2.0)  # 1 m away from the line: covers nothing
    assert coverage([far], line) == 0.0


def test_rollouts_round_trip_through_npz(tmp_path: Path) -> None:
    a, b = straight_run(metres=1.5), straight_run(x0=1.0, metres=0.75)
    b.end = "stall"
    save_rollouts(tmp_path / "x.npz", [a, b])
    back = load_trajectories(tmp_path / "x.npz")
    assert [e for _, e in back] == ["time", "stall"]
    assert np.array_equal(back[0][0], a.poses) and np.array_equal(back[1][0], b.poses)


def test_door_crossings() -> None:
    door = [(0.0, 0.0, 0.9, True)]  # a gap in a horizontal wall at y = 0, x in [-0.45, 0.45]
    through = np.array([[0.1, -1.0], [0.1, -0.03], [0.12, 0.05], [0.1, 1.0]])
    beside = np.array([[1.0, -1.0], [1.0, 1.0]])
    along = np.array([[-2.0, 0.5], [2.0, 0.5]])
    assert door_crossings(through, door) == 1
    assert door_crossings(np.vstack([through, through[::-1]]), door) == 2
    assert door_crossings(beside, door) == 0 and door_crossings(along, door) == 0
    vertical = [(0.0, 0.0, 0.9, False)]
    assert door_crossings(through[:, ::-1], vertical) == 1


def test_top_room_entry_in_office() -> None:
    x0, y0, x1, y1 = OFFICE_TOP_ROOMS[0]
    inside = hand_rollout(np.array([[0.0, 0.0], [(x0 + x1) / 2, (y0 + y1) / 2]]), [FORWARD])
    outside = hand_rollout(np.array([[0.0, 0.0], [0.0, 1.0]]), [FORWARD])
    assert extra_metrics("office", [inside, outside], None)["top_room_entry_share"] == 0.5


def test_cap_share_counts_stalls_and_lost_walls_as_failures() -> None:
    xy = straight_run().poses[:, :2]
    runs = [
        straight_run(),
        hand_rollout(xy, [FORWARD] * 100, "stall"),
        hand_rollout(xy, [FORWARD] * 100, "lost_wall"),
    ]
    runs.append(straight_run(1.0))
    m = rollout_metrics(runs, np.ones((81, 3)))
    assert m["cap_share"] == 0.5
    assert m["stalls"] == 1 and m["lost_walls"] == 1


@pytest.mark.parametrize(
    ("ends", "good", "clean"),
    [
        (["time"] * 8 + ["stall"] * 2, True, True),  # 8 of 10 to the cap
        (["time"] * 8 + ["lost_wall"] * 2, True, True),
        (["time"] * 7 + ["lost_wall"] * 3, True, False),  # no stall anywhere, but 3 lost walls: not clean
        (["time"] * 7 + ["stall", "lost_wall", "lost_wall"], True, False),
        (["time"] * 10, False, False),  # every run to the cap, never in the band
    ],
)
def test_a_clean_follower_reaches_the_cap_in_8_of_10_runs(ends: list[str], good: bool, clean: bool) -> None:
    """The criterion counts a lost wall as a failure just as a stall: the share of runs to the time cap
    must be >= 0.8, and the reward region GOOD >= 70% of the states."""
    xy = straight_run().poses[:, :2]
    runs = [hand_rollout(xy, [FORWARD] * 100, end, good) for end in ends]
    assert clean_follower(runs) is clean
    assert clean_follower([]) is False
