"""The paper's state (section II.B): region bounds, LOW/GOOD/HIGH thresholds and the base-3 state index."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from wallfollow.config import EncoderConfig
from wallfollow.sim.laser import LaserSpec
from wallfollow.task.encoding import GOOD, HIGH, LOW, StateEncoder

FAR_M = 5.0  # HIGH everywhere
SHORT_M = 0.3  # LOW


@pytest.fixture
def encoder() -> StateEncoder:
    return StateEncoder(EncoderConfig())


@pytest.fixture
def bearings() -> NDArray[np.float64]:
    return LaserSpec().bearings_deg


def _scan_with_short_beam(bearings: NDArray[np.float64], bearing_deg: float) -> NDArray[np.float64]:
    """One full scan (1, beams): far everywhere, SHORT_M on the beam at exactly ``bearing_deg``."""
    scan = np.full((1, bearings.size), FAR_M)
    (hit,) = np.nonzero(bearings == bearing_deg)
    assert hit.size == 1, f"no beam at exactly {bearing_deg} deg"
    scan[0, hit[0]] = SHORT_M
    return scan


def test_paper_laser_beams_are_whole_degrees_from_minus_45_to_135(bearings: NDArray[np.float64]) -> None:
    """The paper's LMS200 mounted 45 deg left: 181 beams at -45, -44, ..., 135 deg from the heading."""
    assert bearings.shape == (181,)
    np.testing.assert_array_equal(bearings, np.arange(-45.0, 136.0))


@pytest.mark.parametrize(
    ("bearing_deg", "region"),
    [
        (-45.0, 0),  # first beam: R1's closed lower end
        (-16.0, 0),
        (-15.0, 1),  # a bound belongs to the region above it: R2, not R1
        (0.0, 1),
        (14.0, 1),
        (15.0, 2),  # R3, not R2
        (74.0, 2),
        (75.0, 3),  # R4, not R3
        (134.0, 3),
        (135.0, 3),  # last beam: the last region is closed
    ],
)
def test_short_reading_lands_in_its_region(
    encoder: StateEncoder, bearings: NDArray[np.float64], bearing_deg: float, region: int
) -> None:
    """A single short beam makes exactly its own region LOW; region bounds are [lo, hi), the last [lo, hi]."""
    classes = encoder.regions.classify_ranges(_scan_with_short_beam(bearings, bearing_deg), bearings)
    expected = [HIGH] * 4
    expected[region] = LOW
    assert classes.tolist() == [expected]


def test_region_of_beam_counts(encoder: StateEncoder, bearings: NDArray[np.float64]) -> None:
    """R1 = [-45, -15): 30 beams, R2 = [-15, 15): 30, R3 = [15, 75): 60, R4 = [75, 135]: 61; none left out."""
    regions = encoder.regions.region_of_beam(bearings)
    assert np.bincount(regions, minlength=4).tolist() == [30, 30, 60, 61]
    assert (regions >= 0).all()


@pytest.mark.parametrize(
    ("range_m", "cls"),
    [(0.0, LOW), (0.4999, LOW), (0.5, GOOD), (0.75, GOOD), (1.0, GOOD), (1.0001, HIGH), (8.0, HIGH)],
)
def test_thresholds(encoder: StateEncoder, bearings: NDArray[np.float64], range_m: float, cls: int) -> None:
    """GOOD is the closed band [delta_w - eps_w, delta_w + eps_w] = [0.5, 1.0] m; below LOW, above HIGH."""
    scans = np.full((1, bearings.size), range_m)
    assert encoder.regions.classify_ranges(scans, bearings).tolist() == [[cls] * 4]


def test_region_class_is_of_its_minimum_range(encoder: StateEncoder, bearings: NDArray[np.float64]) -> None:
    """Each region is classed by its minimum: one GOOD beam among HIGH ones makes the region GOOD."""
    scans = np.full((3, bearings.size), FAR_M)
    scans[0, bearings == 100.0] = 0.8  # R4 GOOD
    scans[1, bearings == 100.0] = 0.8
    scans[1, bearings == 101.0] = 0.2  # and LOW beats GOOD in the same region
    scans[2, bearings == -30.0] = 0.7  # R1 GOOD
    scans[2, bearings == 30.0] = 0.1  # R3 LOW
    classes = encoder.regions.classify_ranges(scans, bearings)
    assert classes.tolist() == [[HIGH, HIGH, HIGH, GOOD], [HIGH, HIGH, HIGH, LOW], [GOOD, HIGH, LOW, HIGH]]


def test_n_states_is_81(encoder: StateEncoder) -> None:
    """Four regions of three classes: 3^4 = 81 states; the reward region is R4 (index 3)."""
    assert encoder.n_regions == 4
    assert encoder.n_states == 81
    assert encoder.reward_region == 3


def test_encode_decode_round_trip_all_states(encoder: StateEncoder) -> None:
    """decode then encode gives back each of the 81 states, and decode is a bijection onto {0,1,2}^4."""
    decoded = [encoder.decode(s) for s in range(encoder.n_states)]
    assert len(set(decoded)) == 81
    assert all(len(c) == 4 and set(c) <= {LOW, GOOD, HIGH} for c in decoded)
    classes = np.array(decoded, dtype=np.int8)
    np.testing.assert_array_equal(encoder.encode(classes), np.arange(81))


def test_state_index_is_base_3_with_r1_lowest(encoder: StateEncoder) -> None:
    """s = sum_i c_i 3^i with R1 as the lowest digit."""
    for s in range(81):
        c = encoder.decode(s)
        assert s == c[0] + 3 * c[1] + 9 * c[2] + 27 * c[3]
    rows = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [2, 1, 0, 2]], dtype=np.int8)
    assert encoder.encode(rows).tolist() == [1, 3, 9, 27, 2 + 3 + 54]
    assert encoder.decode(27) == (LOW, LOW, LOW, GOOD)


def test_reward_class_is_r4_digit(encoder: StateEncoder) -> None:
    """reward_class(s) is the class of R4 in s."""
    assert [encoder.reward_class(s) for s in range(81)] == [encoder.decode(s)[3] for s in range(81)]


def test_scan_to_state(encoder: StateEncoder, bearings: NDArray[np.float64]) -> None:
    """The wall 0.75 m away on the left only (R4 GOOD, R1-R3 HIGH) is state 2 + 6 + 18 + 27 = 53."""
    scans = np.full((1, bearings.size), FAR_M)
    scans[0, bearings >= 75.0] = 0.75
    state = encoder.encode(encoder.regions.classify_ranges(scans, bearings))
    assert state.tolist() == [53]
    assert encoder.label(int(state[0])) == "R1=HIGH R2=HIGH R3=HIGH R4=GOOD"


@pytest.mark.parametrize(
    ("bounds", "n_states"),
    [
        ((-45.0, -15.0, 15.0, 45.0, 75.0, 135.0), 243),
        ((-45.0, -15.0, 15.0, 45.0, 75.0, 105.0, 135.0), 729),
    ],
)
def test_more_regions_from_config(
    bounds: tuple[float, ...], n_states: int, bearings: NDArray[np.float64]
) -> None:
    """5 and 6 regions from config bounds give 3^5 = 243 and 3^6 = 729 states, each region with beams."""
    enc = StateEncoder(EncoderConfig(region_bounds_deg=bounds))
    assert enc.n_regions == len(bounds) - 1
    assert enc.n_states == n_states
    classes = np.array([enc.decode(s) for s in range(n_states)], dtype=np.int8)
    np.testing.assert_array_equal(enc.encode(classes), np.arange(n_states))
    # a short beam just above the second-to-last bound lands in the last region
    scan = _scan_with_short_beam(bearings, bounds[-2])
    assert enc.regions.classify_ranges(scan, bearings).tolist() == [[HIGH] * (enc.n_regions - 1) + [LOW]]


def test_label(encoder: StateEncoder) -> None:
    """label() names every region's class, R1 first."""
    assert encoder.label(0) == "R1=LOW R2=LOW R3=LOW R4=LOW"
    assert encoder.label(80) == "R1=HIGH R2=HIGH R3=HIGH R4=HIGH"
    assert encoder.label(1 + 2 * 27) == "R1=GOOD R2=LOW R3=LOW R4=HIGH"
