"""The paper's claims, each decided from a 95% interval over training seeds, never from a mean alone.

A claim is *reproduced* when the whole interval lies on the claim's side of its threshold, *not
reproduced* when the whole interval lies on the other side, and *inconclusive* when the interval
straddles it (more seeds would decide), and so is one seed, which gives no interval. The intervals are
``stats.py``'s: means use the t interval over seeds within the metric's range; shares of seeds use the
exact (Clopper-Pearson) binomial interval; comparisons of two measurements of the same seeds (hallway
against elsewhere, hospital against office) use the t interval of the per-seed differences.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from wallfollow.experiments.stats import Interval, over_seeds

REPRODUCED, NOT_REPRODUCED, INCONCLUSIVE, NOT_MEASURED = (
    "reproduced", "not reproduced", "inconclusive", "not measured",
)  # fmt: skip


def exceeds(iv: Interval, threshold: float) -> str:
    """The claim "the quantity is above ``threshold``"."""
    if iv.n == 0:
        return NOT_MEASURED
    if not iv.has_interval:
        return INCONCLUSIVE
    if iv.low > threshold:
        return REPRODUCED
    if iv.high <= threshold:
        return NOT_REPRODUCED
    return INCONCLUSIVE


def under(iv: Interval, threshold: float) -> str:
    """The claim "the quantity is below ``threshold``"."""
    if iv.n == 0:
        return NOT_MEASURED
    if not iv.has_interval:
        return INCONCLUSIVE
    if iv.high < threshold:
        return REPRODUCED
    if iv.low >= threshold:
        return NOT_REPRODUCED
    return INCONCLUSIVE


def all_of(*verdicts: str) -> str:
    """A claim made of parts: refuted by any refuted part, reproduced only when every part is."""
    if NOT_MEASURED in verdicts:
        return NOT_MEASURED
    if NOT_REPRODUCED in verdicts:
        return NOT_REPRODUCED
    return REPRODUCED if all(v == REPRODUCED for v in verdicts) else INCONCLUSIVE


Values = Callable[[str, str], dict[int, float]]  # (eval key, metric) -> {seed: value}


def paired(values: Values, a: tuple[str, str], b: tuple[str, str]) -> Interval:
    """Interval of the per-seed difference a - b over the seeds that measured both."""
    va, vb = values(*a), values(*b)
    return Interval.of_mean([va[s] - vb[s] for s in sorted(va.keys() & vb.keys())])


def claims_section(results: list[dict[str, Any]], plans: dict[str, tuple[int, int]]) -> list[str]:
    """Report lines: one paragraph per paper claim and config; ``plans`` maps config -> (s1, s2)."""
    lines = [
        "## The paper's claims against the numbers",
        "",
        "Each verdict comes from a 95% interval over training seeds, shown as `mean [low, high]`: "
        "**reproduced** when the whole interval is on the claim's side of its threshold, **not "
        "reproduced** when it is wholly on the other side, **inconclusive** when it straddles the "
        "threshold. Shares of seeds use the exact binomial interval; comparisons within the same seeds "
        "use the interval of the per-seed differences.",
        "",
    ]
    for name, (s1, s2) in plans.items():
        lines += [f"### `{name}`", ""]
        lines += [f"{i}. {p}" for i, p in enumerate(_paragraphs(_values_of(results, name), s1, s2), 1)]
        lines.append("")
    return lines


def _values_of(results: list[dict[str, Any]], config: str) -> Values:
    def values(key: str, metric: str) -> dict[int, float]:
        out = {}
        for r in results:
            m = r["evals"].get(key, {}) if r["config"] == config else {}
            if metric in m and m[metric] is not None and math.isfinite(float(m[metric])):
                out[int(r["seed"])] = float(m[metric])
        return out

    return values


def _mean(values: Values, key: str, metric: str) -> Interval:
    """The metric's interval over seeds, within its range."""
    return over_seeds(metric, values(key, metric).values())


def _bold(verdict: str) -> str:
    return f"**{verdict}**"


def _paragraphs(values: Values, s1: int, s2: int) -> list[str]:
    """One paragraph per claim: small room, office after stage 1 and 2, hallway, hospital."""
    return [
        _small_room(values, s1),
        *_office(values, s1, s2),
        _hallway(values, f"{s2}-office"),
        *_hospital(values, s2),
    ]


def _small_room(values: Values, s1: int) -> str:
    k1s = f"{s1}-small_room"
    clean = values(k1s, "clean_follower")
    share = Interval.of_share(int(sum(clean.values())), len(clean))
    tib, cap = _mean(values, k1s, "time_in_band"), _mean(values, k1s, "cap_share")
    return (
        f"*After {s1} episodes it follows the wall in the small room (Fig. 2).* "
        f"{_bold(exceeds(share, 0.5))}: "
        f"{int(sum(clean.values()))}/{len(clean)} seeds are clean followers there, share "
        f"{share.text(percent=True)}; time in band {tib.text()}, share of runs to the time cap "
        f"{cap.text(percent=True)}. (Reproduced when the share's interval is above one half.)"
    )


def _office(values: Values, s1: int, s2: int) -> list[str]:
    k1o, k2o = f"{s1}-office", f"{s2}-office"
    top1, top2 = _mean(values, k1o, "top_room_entry_share"), _mean(values, k2o, "top_room_entry_share")
    cov1, cov2 = _mean(values, k1o, "coverage"), _mean(values, k2o, "coverage")
    st = _mean(values, k2o, "stalls_per_100m")
    return [
        f"*After {s1} episodes it fails to follow the wall through the office and does not enter the two "
        f"top rooms (Fig. 4).* {_bold(under(top1, 0.5))}: share of rollouts starting outside them that enter "
        f"a top room (room A or B, either side of the top hallway) {top1.text(percent=True)}; wall-line "
        f"coverage {cov1.text()} (after {s2}: {cov2.text()}). (Reproduced when the interval is below one "
        "half.)",
        f"*After {s2} episodes it follows the wall in the office without collisions (Fig. 5).* "
        f"{_bold(under(st, 0.1))}: {st.text()} stalls per 100 m. (Reproduced when the interval is below 0.1 "
        "stalls per 100 m.)",
        f"*After {s2} episodes it enters the rooms it goes by (Fig. 5).* {_bold(exceeds(top2, 0.5))}: share "
        f"of rollouts starting outside the top rooms that enter one {top2.text(percent=True)}; coverage "
        f"{cov2.text()}. (Reproduced when the interval is above one half.)",
    ]


def _hallway(values: Values, k2o: str) -> str:
    osc = paired(values, (k2o, "hallway_oscillation_per_m"), (k2o, "elsewhere_oscillation_per_m"))
    slow = paired(values, (k2o, "elsewhere_speed_mps"), (k2o, "hallway_speed_mps"))
    ho, eo = (
        _mean(values, k2o, "hallway_oscillation_per_m"),
        _mean(values, k2o, "elsewhere_oscillation_per_m"),
    )
    return (
        f"*In the narrow top hallway it oscillates and moves slowly (Fig. 5).* "
        f"{_bold(all_of(exceeds(osc, 0.0), exceeds(slow, 0.0)))}: turn switches per m {ho.text()} in the "
        f"hallway against {eo.text()} elsewhere, per-seed difference {osc.text()}; speed elsewhere minus "
        f"in the hallway {slow.text(3)} m/s ({osc.n} seeds reached the hallway). (Reproduced when both "
        "differences are above 0.)"
    )


def _hospital(values: Values, s2: int) -> list[str]:
    k2o, k2h = f"{s2}-office", f"{s2}-hospital"
    door = _mean(values, k2h, "door_passage_share")
    tib6, st6 = _mean(values, k2h, "time_in_band"), _mean(values, k2h, "stalls_per_100m")
    cap6 = _mean(values, k2h, "cap_share")
    z6, z5 = _mean(values, k2h, "zero_q_share"), _mean(values, k2o, "zero_q_share")
    dz = paired(values, (k2h, "zero_q_share"), (k2o, "zero_q_share"))
    return [
        f"*In the hospital it cannot enter the small (0.9 m) doors (Fig. 6).* {_bold(under(door, 0.5))}: "
        f"share of rollouts through any door {door.text(percent=True)}. (Reproduced when the interval is "
        "below one half.)",
        f"*In the hospital it usually follows the wall but sometimes collides (Fig. 6).* "
        f"{_bold(all_of(exceeds(tib6, 0.5), exceeds(st6, 0.0)))}: time in band {tib6.text()}, share of "
        f"runs to the time cap {cap6.text(percent=True)}, {st6.text()} stalls per 100 m. (Reproduced "
        "when time in band is above one half and stalls above 0.)",
        f"*In the hospital it meets many '0' states (Q row all zero).* "
        f"{_bold(all_of(exceeds(dz, 0.0), exceeds(z6, 0.05)))}: share of state visits {z6.text(3)} there "
        f"against {z5.text(3)} in the office, per-seed difference {dz.text(3)}. (Reproduced when the "
        "difference is above 0 and the hospital's share above 5%.)",
    ]
