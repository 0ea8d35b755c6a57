"""The one statistics module against hand-computed values: t and exact binomial intervals, bounds kept,
one seed without an interval everywhere alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.test_metrics import straight_run
from wallfollow.experiments.stats import (
    BOUNDS,
    NON_NEGATIVE,
    SHARE,
    UNBOUNDED,
    Interval,
    bounds_of,
    cell,
    mean_band,
    over_seeds,
    t_half_width,
)
from wallfollow.run.metrics import evaluation_metrics

T_975_2 = 4.302652729911275  # t(0.975, 2 degrees of freedom)
T_975_1 = 12.706204736174707  # t(0.975, 1)


def test_t_interval_matches_hand_computation() -> None:
    iv = Interval.of_mean([1.0, 2.0, 3.0])
    half = T_975_2 * 1.0 / math.sqrt(3.0)  # t * s / sqrt(n), s = 1
    assert iv.mean == 2.0 and iv.n == 3 and iv.has_interval
    assert iv.low == pytest.approx(2.0 - half) and iv.high == pytest.approx(2.0 + half)
    assert float(t_half_width(np.array([1.0, 2.0, 3.0]))) == pytest.approx(half)


def test_nan_and_none_are_not_seeds() -> None:
    iv = Interval.of_mean([1.0, math.nan, None, 3.0, math.inf])
    assert iv.n == 2 and iv.mean == 2.0
    assert iv.high - iv.mean == pytest.approx(T_975_1 * math.sqrt(2.0) / math.sqrt(2.0))  # s = sqrt(2)


def test_bounds_clip_the_t_interval_only_where_it_leaves_the_range() -> None:
    shares = [0.2, 0.9]  # mean 0.55, half-width t(1) * 0.495 / sqrt(2) = 4.45: far outside [0, 1]
    iv = Interval.of_mean(shares, SHARE)
    assert iv.mean == pytest.approx(0.55) and (iv.low, iv.high) == (0.0, 1.0)
    free = Interval.of_mean(shares)
    assert free.low < 0.0 and free.high > 1.0
    tight, free_tight = Interval.of_mean([0.50, 0.52, 0.54], SHARE), Interval.of_mean([0.50, 0.52, 0.54])
    assert (tight.low, tight.high) == (free_tight.low, free_tight.high)  # well inside: not clipped
    durations = Interval.of_mean([1.0, 30.0], NON_NEGATIVE)
    assert durations.low == 0.0 and durations.high == pytest.approx(15.5 + T_975_1 * 14.5)


def test_exact_binomial_share_matches_hand_values() -> None:
    iv = Interval.of_share(5, 10)
    assert iv.mean == 0.5
    assert iv.low == pytest.approx(0.18708, abs=1e-5) and iv.high == pytest.approx(0.81292, abs=1e-5)
    none = Interval.of_share(0, 2)  # 0 of 2: [0, 1 - 0.025 ** (1 / 2)]
    assert (none.mean, none.low) == (0.0, 0.0) and none.high == pytest.approx(1 - math.sqrt(0.025))
    every = Interval.of_share(2, 2)
    assert every.low == pytest.approx(math.sqrt(0.025)) and every.high == 1.0


def test_one_seed_has_a_mean_and_no_interval() -> None:
    for iv in (Interval.of_mean([0.7], SHARE), Interval.of_share(1, 1), over_seeds("coverage", [0.7])):
        assert iv.n == 1 and not iv.has_interval and math.isnan(iv.low) and math.isnan(iv.high)
    assert Interval.of_mean([0.7]).text() == "0.70 (1 seed: no interval)"
    assert cell(Interval.of_mean([0.7]), 3, 1) == "0.700"  # a table prints the mean alone
    assert cell(Interval.of_mean([0.7]), 3, 2) == "0.700 (n=1)"
    nothing = Interval.of_mean([])
    assert nothing.n == 0 and nothing.text() == "not measured" and cell(nothing, 3, 2) == "-"


def test_cells_and_text_show_the_bounded_interval() -> None:
    iv = Interval.of_mean([0.2, 0.9], SHARE)
    assert cell(iv, 3, 2) == "0.550 [0.000, 1.000]"
    assert iv.text(percent=True) == "55% [0%, 100%]"


def test_a_share_of_seeds_uses_the_exact_interval_and_metrics_their_bounds() -> None:
    clean = over_seeds("clean_follower", [1.0, 0.0, 1.0, None])
    assert clean.mean == pytest.approx(2 / 3) and clean.n == 3
    exact = Interval.of_share(2, 3)
    assert (clean.low, clean.high) == (exact.low, exact.high)
    stalls = over_seeds("stalls_per_100m", [0.0, 10.0])
    assert stalls.low == 0.0 and stalls.high > 10.0
    diff = over_seeds("a difference", [-1.0, 1.0])  # unknown quantities are unbounded
    assert diff.low < -1.0 and bounds_of("a difference") == UNBOUNDED


def test_every_metric_has_its_bounds() -> None:
    line = np.zeros((0, 2))
    for world in ("office", "hospital", "small_room"):
        metrics = evaluation_metrics(world, [straight_run()], np.ones((81, 3)), line, [(0.0, 0.0, 0.9, True)])
        missing = [m for m in metrics if m not in BOUNDS]
        assert missing == [], f"add {missing} to stats.BOUNDS"
        for m, v in metrics.items():
            lo, hi = BOUNDS[m]
            assert not (isinstance(v, float) and math.isfinite(v)) or lo <= v <= hi, m


def test_the_learning_curve_band_stays_in_range() -> None:
    lengths = np.array([[0.25, 0.25, 30.0], [10.0, 0.25, 0.5]])  # two runs, three episodes [s]
    mean, low, high = mean_band(lengths, bounds_of("sim_s"))
    assert low is not None and high is not None
    assert (low >= 0.0).all() and low[0] == 0.0 and low[1] == 0.25  # equal runs: zero width
    half = T_975_1 * np.std(lengths, axis=0, ddof=1) / math.sqrt(2)
    assert high == pytest.approx(mean + half)
    one = mean_band(lengths[:1], bounds_of("sim_s"))
    assert one[1] is None and one[2] is None and (one[0] == lengths[0]).all()
