"""Failure-replay starts (the paper's future work): where the greedy policy fails, start learning there.

"Save the position a few seconds before failing and use it to generate initial positions for ε-greedy
learning." A learner entering a ``starts = "failure_replay"`` stage runs its greedy policy from
``replay_probes`` start poses of the stage's world; for every probe that ends in a stall or loses the
wall, the pose ``replay_before_s`` before the failure (for a lost wall: before its final run of HIGH
readings began) becomes a start pose of the stage's episodes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import Config, StageConfig
from wallfollow.run.evaluate import rollout
from wallfollow.task.task import END_LOST_WALL, END_STALL, WallFollowTask, WallFollowTasks


def failure_starts(
    cfg: Config,
    stage: StageConfig,
    q: NDArray[np.float64],
    rng: np.random.Generator,
    on: WallFollowTasks | None = None,
) -> NDArray[np.float64]:
    """Start poses (m, 3) a few seconds before each failure of ``q``'s greedy policy in ``stage``'s world;
    every random draw (probe starts, tie-breaks) comes from ``rng``. m = 0 when no probe failed. ``on``:
    the stage's own task, whose map and start poses the probes share (else they are loaded again)."""
    task = WallFollowTask(cfg, stage.world, stage.replay_probe_s, on)
    policy = GreedyPolicy(q)
    back = round(stage.replay_before_s / task.state_s)
    poses = []
    for start in task.starts.sample(rng, stage.replay_probes):
        r = rollout(task, policy, rng, start)
        if r.end not in (END_STALL, END_LOST_WALL):
            continue
        failed_at = r.actions.size if r.end == END_STALL else round(r.survival_s / task.state_s)
        poses.append(r.poses[max(0, failed_at - back)])
    return np.array(poses, dtype=np.float64).reshape(-1, 3)
