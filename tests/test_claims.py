"""Claim verdicts come from intervals: a mean on the claim's side with an interval across the line is
inconclusive, never reproduced."""

from __future__ import annotations

import math
from typing import Any

from wallfollow.experiments.claims import (
    INCONCLUSIVE,
    NOT_MEASURED,
    NOT_REPRODUCED,
    REPRODUCED,
    all_of,
    claims_section,
    exceeds,
    paired,
    under,
)
from wallfollow.experiments.stats import Interval


def test_one_value_or_none_decides_nothing() -> None:
    one = Interval.of_mean([5.0])
    assert one.n == 1 and one.mean == 5.0 and not one.has_interval
    assert exceeds(one, 0.0) == INCONCLUSIVE and under(one, 10.0) == INCONCLUSIVE
    share = Interval.of_share(1, 1)
    assert exceeds(share, 0.5) == INCONCLUSIVE and under(share, 0.5) == INCONCLUSIVE
    empty = Interval.of_mean([math.nan])
    assert empty.n == 0 and exceeds(empty, 0.0) == NOT_MEASURED and under(empty, 0.0) == NOT_MEASURED


def test_share_verdicts_use_the_exact_interval() -> None:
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


def test_one_seed_is_inconclusive_and_shows_no_interval() -> None:
    lines = claims_section(_results([1.0], [0.5]), {"c": (10, 12)})
    hallway = next(line for line in lines if "narrow top hallway" in line)
    assert "**inconclusive**" in hallway
    assert "1.00 (1 seed: no interval)" in hallway and "∞" not in hallway and "[" not in hallway


def test_a_bounded_quantity_keeps_its_range_in_the_claims() -> None:
    # door passage share of 0 and 1: the t interval would reach far below 0 and above 1
    results = [{"config": "c", "seed": s, "evals": {"12-hospital": {"door_passage_share": v}}}
               for s, v in enumerate([0.0, 1.0])]  # fmt: skip
    door = next(line for line in claims_section(results, {"c": (10, 12)}) if "doors" in line)
    assert "50% [0%, 100%]" in door
