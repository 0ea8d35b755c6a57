"""Claim verdicts come from intervals: a mean on the claim's side with an interval across the line is
inconclusive, never reproduced."""

from __future__ import annotations

import math
from typing import Any

import pytest

from wallfollow.experiments.claims import (
    INCONCLUSIVE,
    NOT_MEASURED,
    NOT_REPRODUCED,
    REPRODUCED,
    Interval,
    all_of,
    claims_section,
    exceeds,
    paired,
    under,
)


def test_t_interval_matches_hand_computation() -> None:
    iv = Interval.of_mean([1.0, 2.0, 3.0])
    half = 4.302652729911275 * 1.0 / math.sqrt(3.0)  # t(0.975, 2) * s / sqrt(n)
    assert iv.mean == 2.0 and iv.n == 3
    assert iv.low == pytest.approx(2.0 - half) and iv.high == pytest.approx(2.0 + half)


def test_one_value_or_none_decides_nothing() -> None:
    one = Interval.of_mean([5.0])
    assert (one.low, one.high) == (-math.inf, math.inf)
    assert exceeds(one, 0.0) == INCONCLUSIVE
    empty = Interval.of_mean([math.nan])
    assert empty.n == 0 and exceeds(empty, 0.0) == NOT_MEASURED and under(empty, 0.0) == NOT_MEASURED


def test_exact_binomial_share() -> None:
    iv = Interval.of_share(5, 10)
    assert iv.mean == 0.5
    assert iv.low == pytest.approx(0.18708, abs=1e-4) and iv.high == pytest.approx(0.81292, abs=1e-4)
    assert exceeds(Interval.of_share(19, 20), 0.5) == REPRODUCED
    assert exceeds(Interval.of_share(0, 20), 0.5) == NOT_REPRODUCED
    assert exceeds(Interval.of_share(7, 10), 0.5) == INCONCLUSIVE  # 70% of 10 is not enough to say


def test_verdicts_need_the_whole_interval() -> None:
    iv = Interval(0.3, 0.1, 0.5, 10)
    assert exceeds(iv, 0.0) == REPRODUCED and under(iv, 0.0) == NOT_REPRODUCED
    assert exceeds(iv, 0.3) == INCONCLUSIVE and under(iv, 0.3) == INCONCLUSIVE
    assert exceeds(iv, 0.5) == NOT_REPRODUCED and under(iv, 0.6) == REPRODUCED
    assert all_of(REPRODUCED, REPRODUCED) == REPRODUCED
    assert all_of(REPRODUCED, INCONCLUSIVE) == INCONCLUSIVE
    assert all_of(INCONCLUSIVE, NOT_REPRODUCED) == NOT_REPRODUCED
    assert all_of(REPRODUCED, NOT_MEASURED) == NOT_MEASURED


def test_paired_difference_uses_the_same_seeds() -> None:
    data = {("a", "m"): {0: 2.0, 1: 3.0, 2: 4.0, 3: 9.0}, ("b", "m"): {0: 1.0, 1: 2.0, 2: 3.0}}
    iv = paired(lambda k, m: data[(k, m)], ("a", "m"), ("b", "m"))
    assert iv.n == 3 and iv.mean == 1.0 and iv.low == iv.high == 1.0  # seed 3 has no partner


def _results(hallway: list[float], elsewhere: list[float]) -> list[dict[str, Any]]:
    out = []
    for seed, (h, e) in enumerate(zip(hallway, elsewhere, strict=True)):
        office = {"hallway_oscillation_per_m": h, "elsewhere_oscillation_per_m": e,
                  "hallway_speed_mps": 0.1, "elsewhere_speed_mps": 0.2}  # fmt: skip
        out.append({"config": "c", "seed": seed, "evals": {"12-office": office}})
    return out


def test_a_noisy_higher_mean_is_inconclusive_not_reproduced() -> None:
    # hallway switch rate is higher on average, but two seeds of four say the opposite
    lines = claims_section(_results([3.0, 0.1, 2.5, 0.2], [0.5, 0.6, 0.4, 0.7]), {"c": (10, 12)})
    hallway = next(line for line in lines if "narrow top hallway" in line)
    assert "**inconclusive**" in hallway
    lines = claims_section(_results([1.0, 1.1, 1.2, 1.3], [0.5, 0.6, 0.4, 0.7]), {"c": (10, 12)})
    hallway = next(line for line in lines if "narrow top hallway" in line)
    assert "**reproduced**" in hallway
    # claims without data say so instead of guessing
    assert any("hospital" in line and "**not measured**" in line for line in lines)
