"""Laser noise drawn ahead for the compiled episodes, exactly as the step-by-step loop draws it.

The step-by-step loop draws one row of noise (a value per beam) from the robot's Generator at every scan.
The compiled loops read rows drawn ahead in chunks instead. A chunk never spans another draw from that
Generator (the caller sizes it, or settles first), and before any other draw the Generator is *settled*:
set back to its state before the chunk, then made to draw only the rows that were used. So its state, and
every later draw, is what the step-by-step loop would have left. (``Generator.normal`` fills an array
value by value, so one call of k rows draws what k calls of one row do.)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

CHUNK_ROWS = 16  # scans per chunk at most


class NoiseAhead:
    """Rows of laser noise drawn ahead, per robot: ``buffer[n, :drawn[n]]``, of which ``used[n]`` were read.

    Args:
        n_robots: how many robots, each with its own Generator.
        beams: values per row.
        std_m: the noise's standard deviation [m]; 0 for a noise-free laser (empty buffer, nothing drawn).
        rows: rows per chunk at most.
    """

    def __init__(self, n_robots: int, beams: int, std_m: float, rows: int = CHUNK_ROWS) -> None:
        self.std_m, self.beams = std_m, beams
        self.buffer: NDArray[np.float64] = np.zeros(
            (n_robots, rows, beams) if std_m > 0 else (n_robots, 0, 0)
        )
        self.drawn = np.zeros(n_robots, dtype=np.int64)
        self.used = np.zeros(n_robots, dtype=np.int64)
        self._before: list[Any] = [None] * n_robots  # each Generator's state before its chunk

    @property
    def args(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None:
        """(rows drawn, rows used, noise) as the compiled loops take them; None for a noise-free laser."""
        return (self.drawn, self.used, self.buffer) if self.std_m > 0 else None

    def draw(self, n: int, rng: np.random.Generator, rows: int | None = None) -> None:
        """Draw robot n's next chunk (``rows`` at most) from its Generator; the previous one is used up."""
        k = self.buffer.shape[1] if rows is None else min(rows, self.buffer.shape[1])
        self._before[n] = rng.bit_generator.state
        self.buffer[n, :k] = rng.normal(0.0, self.std_m, (k, self.beams))
        self.drawn[n], self.used[n] = k, 0

    def settle(self, n: int, rng: np.random.Generator) -> None:
        """Leave robot n's Generator as if only the rows read had been drawn (before any other draw)."""
        used, drawn = int(self.used[n]), int(self.drawn[n])
        if used < drawn:
            rng.bit_generator.state = self._before[n]
            if used:
                rng.normal(0.0, self.std_m, (used, self.beams))
        self.drawn[n] = self.used[n] = 0
