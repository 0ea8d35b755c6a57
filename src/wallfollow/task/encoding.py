"""The paper's state: four laser regions, each's minimum range as LOW / GOOD / HIGH, 3^4 = 81 states.

How we read Fig. 1: the 180 deg scan, its centre beam 45 deg left of the heading, covers -45..135 deg from
the heading. Cut into thirds it gives [-45, 15), [15, 75) and [75, 135]; the frontward-facing third, the
one that contains the heading, is halved. So R1 = [-45, -15) (front right), R2 = [-15, 15) (ahead),
R3 = [15, 75) (front left) and R4 = [75, 135] (left, the wall side): the reward ("goal") region.

With ``encoder.sonar`` (ours, issue 15) the sonar region is one more, binary digit above the laser's:
``s = laser state + 3**regions * near`` (162 states for the paper's regions). The laser state is
``s % 3**regions``, a clear sonar leaves it unchanged, and the reward reads the laser regions alone.
With ``encoder.sonar_clear_m`` (hysteresis) the sonar's column may read BETWEEN its thresholds; its digit
is then the last state's, CLEAR at an episode's start: the task's rules (``task/_kernels``) keep it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import EncoderConfig
from wallfollow.sim.laser import RangeRegions
from wallfollow.sim.sonar import BETWEEN, SonarRegion

LOW, GOOD, HIGH = 0, 1, 2
CLASS_NAMES = ("LOW", "GOOD", "HIGH")


class StateEncoder:
    """Region classes <-> state index: ``s = sum_i class_i * 3**i`` with R1 as the lowest digit, and the
    sonar's class (0 clear, 1 near) as the highest digit, of weight ``3**regions``, if there is a sonar."""

    def __init__(self, cfg: EncoderConfig) -> None:
        self.regions = RangeRegions(
            tuple(cfg.region_bounds_deg), cfg.distance_m - cfg.tolerance_m, cfg.distance_m + cfg.tolerance_m
        )
        self.n_regions = self.regions.n_regions
        sonar = None if cfg.sonar is None else tuple(cfg.sonar)
        self.sonar = None if sonar is None else SonarRegion(sonar, cfg.sonar_near, clear_m=cfg.sonar_clear_m)
        # The classes' column that keeps its last digit where it reads BETWEEN: the sonar's with
        # hysteresis, else none (-1).
        held = self.sonar is not None and self.sonar.clear_m is not None
        self.held_column = self.n_regions if held else -1
        self.n_laser_states = 3**self.n_regions
        self.n_states = self.n_laser_states * (1 if self.sonar is None else 2)
        self.reward_region = cfg.reward_region - 1  # 0-based
        # Digit weights of the classes' columns: the laser regions', then the sonar's.
        self.powers = 3 ** np.arange(self.n_regions + (self.sonar is not None), dtype=np.int64)
        # The reward region's class in every state, for vectorised lookups: reward_classes[states].
        laser_states = np.arange(self.n_states) % self.n_laser_states
        self.reward_classes: NDArray[np.int64] = (laser_states // 3**self.reward_region) % 3

    def encode(self, classes: NDArray[np.int8]) -> NDArray[np.int64]:
        """State indices (N,) of classes (N, regions [+ 1 for the sonar]). A sonar reading BETWEEN has no
        state without the last one (the task's rules give it), so it is refused."""
        if self.held_column >= 0 and bool((classes[:, self.held_column] == BETWEEN).any()):
            raise ValueError("a sonar class BETWEEN its thresholds needs the last state: the task's rules")
        out: NDArray[np.int64] = classes.astype(np.int64) @ self.powers
        return out

    def decode(self, state: int) -> tuple[int, ...]:
        """The laser regions' classes of one state index (the sonar's: :meth:`sonar_near`)."""
        return tuple(int(state // 3**i) % 3 for i in range(self.n_regions))

    def sonar_near(self, state: int) -> bool:
        """Whether the sonar region reads near in ``state`` (False without a sonar)."""
        return bool(state >= self.n_laser_states)

    def reward_class(self, state: int) -> int:
        """The reward region's class in ``state``."""
        return int(self.reward_classes[state])

    def label(self, state: int) -> str:
        """e.g. ``R1=HIGH R2=HIGH R3=GOOD R4=GOOD`` (and ``S=NEAR`` or ``S=CLEAR`` with a sonar)."""
        laser = " ".join(f"R{i + 1}={CLASS_NAMES[c]}" for i, c in enumerate(self.decode(state)))
        if self.sonar is None:
            return laser
        return f"{laser} S={'NEAR' if self.sonar_near(state) else 'CLEAR'}"
