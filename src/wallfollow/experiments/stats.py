"""The project's one statistics module: 95% intervals over training seeds, bounded where the quantity is.

* A mean over seeds uses the t interval (n - 1 degrees of freedom), clipped to the quantity's range
  (:data:`BOUNDS`: a share stays in [0, 1], a duration, count or distance >= 0).
* A share of seeds (a yes / no per seed, :data:`SEED_SHARES`) uses the exact (Clopper-Pearson) binomial
  interval, which is inside [0, 1] by construction.
* One seed gives a mean and no interval, everywhere alike: tables print the mean alone, ``sweep.json``
  has no low / high, and a claim decides nothing (see ``claims.py``). No seed is "not measured".

``scipy.stats`` is imported where an interval is computed: it takes over a second to import, which
commands that only parse or draw (a sweep file's check, ``wallfollow plot``) need not pay.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

LEVEL = 0.95
T_QUANTILE = 0.975  # two-sided 95%
UNBOUNDED = (-math.inf, math.inf)
SHARE = (0.0, 1.0)
NON_NEGATIVE = (0.0, math.inf)

# The range of every quantity averaged over seeds: each metric of ``run/metrics.py`` (a new metric adds
# its line here; tests/test_stats.py checks that every metric has one) and the episode-log columns the
# learning curves average. Differences between two measurements are unbounded.
BOUNDS: dict[str, tuple[float, float]] = {
    "rollouts": NON_NEGATIVE,
    "time_in_band": SHARE,
    "cap_share": SHARE,
    "lost_walls": NON_NEGATIVE,
    "stalls": NON_NEGATIVE,
    "stalls_per_100m": NON_NEGATIVE,
    "mean_survival_s": NON_NEGATIVE,
    "coverage": SHARE,
    "mean_speed_mps": NON_NEGATIVE,
    "distance_m": NON_NEGATIVE,
    "oscillation_per_m": NON_NEGATIVE,
    "states_visited": NON_NEGATIVE,
    "zero_q_share": SHARE,
    "top_room_entry_share": SHARE,
    "hallway_oscillation_per_m": NON_NEGATIVE,
    "hallway_speed_mps": NON_NEGATIVE,
    "elsewhere_oscillation_per_m": NON_NEGATIVE,
    "elsewhere_speed_mps": NON_NEGATIVE,
    "door_passage_share": SHARE,
    "door_passages": NON_NEGATIVE,
    "clean_follower": SHARE,
    "sim_s": NON_NEGATIVE,  # episodes.csv: episode length [s]
    "return": UNBOUNDED,  # episodes.csv: the episode's return
}
SEED_SHARES = frozenset({"clean_follower"})  # one yes / no per seed: the share of seeds, exact interval


def bounds_of(quantity: str) -> tuple[float, float]:
    """The range of ``quantity`` (a metric or episode-log column); unbounded when it has none."""
    return BOUNDS.get(quantity, UNBOUNDED)


@dataclass(frozen=True)
class Interval:
    """A 95% interval [low, high] around an estimate from n seeds.

    n = 0: nothing measured (all NaN); n = 1: the mean and no interval (low and high NaN).
    """

    mean: float
    low: float
    high: float
    n: int

    @property
    def has_interval(self) -> bool:
        """Whether there is an interval to decide from (two seeds or more)."""
        return self.n >= 2

    @classmethod
    def of_mean(cls, values: Iterable[float | None], bounds: tuple[float, float] = UNBOUNDED) -> Interval:
        """t interval of the mean of the finite values (None and NaN are skipped), clipped to ``bounds``."""
        x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
        if x.size == 0:
            return cls(math.nan, math.nan, math.nan, 0)
        mean = float(x.mean())
        if x.size < 2:
            return cls(mean, math.nan, math.nan, 1)
        half = float(t_half_width(x))
        return cls(mean, max(bounds[0], mean - half), min(bounds[1], mean + half), int(x.size))

    @classmethod
    def of_share(cls, successes: int, n: int) -> Interval:
        """Exact (Clopper-Pearson) binomial interval of a share of ``successes`` out of ``n``."""
        if n == 0:
            return cls(math.nan, math.nan, math.nan, 0)
        if n == 1:
            return cls(successes / n, math.nan, math.nan, 1)
        from scipy import stats

        ci = stats.binomtest(successes, n).proportion_ci(LEVEL, method="exact")
        return cls(successes / n, float(ci.low), float(ci.high), n)

    def text(self, digits: int = 2, percent: bool = False) -> str:
        """``mean [low, high]`` for the report; the mean alone, said so, for one seed."""
        if self.n == 0:
            return "not measured"

        def f(v: float) -> str:
            return f"{v:.0%}" if percent else f"{v:.{digits}f}"

        if not self.has_interval:
            return f"{f(self.mean)} (1 seed: no interval)"
        return f"{f(self.mean)} [{f(self.low)}, {f(self.high)}]"


def over_seeds(quantity: str, values: Iterable[float | None]) -> Interval:
    """The interval of ``quantity`` over seeds (one value per seed; None and NaN skipped): the exact
    binomial interval for a share of seeds, else the t interval of the mean within the quantity's bounds."""
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    if quantity in SEED_SHARES:
        return Interval.of_share(int(sum(v > 0 for v in finite)), len(finite))
    return Interval.of_mean(finite, bounds_of(quantity))


def t_half_width(samples: NDArray[np.float64], axis: int = 0) -> NDArray[np.float64]:
    """Half-width of the 95% t interval of the mean over ``axis`` (at least two samples)."""
    from scipy import stats

    n = samples.shape[axis]
    if n < 2:
        raise ValueError("a t interval needs at least two samples")
    half = stats.t.ppf(T_QUANTILE, n - 1) * samples.std(axis=axis, ddof=1) / math.sqrt(n)
    return np.asarray(half, dtype=np.float64)


def mean_band(
    samples: NDArray[np.float64], bounds: tuple[float, float] = UNBOUNDED
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """(mean, low, high) over the first axis (runs) of ``samples`` (runs, points): the 95% t band
    clipped to ``bounds``; low and high are None for a single run (no band)."""
    mean: NDArray[np.float64] = samples.mean(axis=0)
    if samples.shape[0] < 2:
        return mean, None, None
    half = t_half_width(samples)
    return mean, np.maximum(mean - half, bounds[0]), np.minimum(mean + half, bounds[1])


def cell(iv: Interval, digits: int, n_row: int) -> str:
    """A table cell: ``mean [low, high]``; the mean alone for one seed; ``-`` when nothing was measured;
    ``(n=K)`` when fewer seeds than the row's ``n_row`` measured it."""
    if iv.n == 0:
        return "-"
    text = f"{iv.mean:.{digits}f}"
    if iv.has_interval:
        text += f" [{iv.low:.{digits}f}, {iv.high:.{digits}f}]"
    if iv.n != n_row:
        text += f" (n={iv.n})"
    return text


# How every report explains its intervals, in the same words.
EXPLAINED = (
    "Each number is the mean over training seeds with its 95% interval, `mean [low, high]`: the t interval "
    "(n - 1 degrees of freedom) clipped to the quantity's range (a share stays in [0, 1]; a rate, duration, "
    "distance or count >= 0), and for a share of seeds the exact (Clopper-Pearson) binomial interval. One "
    "seed gives the mean alone (no interval); a cell over fewer seeds than its row names its n."
)
