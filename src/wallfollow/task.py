"""One robot's wall-following problem: the paper's encoder, reward and episode rules on a simulated world."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import Config
from wallfollow.encoding import GOOD, HIGH, StateEncoder
from wallfollow.reward import reward_table
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.maps import LoadedMap, load_map
from wallfollow.sim.robot import RobotModel
from wallfollow.sim.starts import StartSampler
from wallfollow.sim.world import World

END_STALL, END_LOST_WALL, END_TIME = "stall", "lost_wall", "time"


@dataclass(frozen=True, slots=True)
class Step:
    """What one state transition returns."""

    state: int
    reward: float
    terminated: bool  # stall or wall lost: no bootstrapping
    truncated: bool  # time cap: bootstrap from the next state
    end: str  # "" while the episode runs, else END_STALL, END_LOST_WALL or END_TIME
    stalled: bool


def action_commands(cfg: Config) -> NDArray[np.float64]:
    """(3, 2) table of (v [m/s], omega [rad/s]) for forward, turn left, turn right."""
    a = cfg.actions
    w = math.radians(a.turn_degps)
    return np.array([[a.forward_mps, 0.0], [a.turn_mps, w], [a.turn_mps, -w]])


def make_world(cfg: Config, loaded: LoadedMap, n_robots: int = 1) -> World:
    """The simulated world for a config: Pioneer 3DX with the configured limits and laser."""
    lz = cfg.laser
    laser = LaserSpec(
        lz.fov_deg, lz.beams, lz.max_range_m, lz.mount_x_m, lz.mount_y_m, lz.mount_yaw_deg, lz.noise_std_m
    )
    robot = RobotModel(
        max_speed_mps=cfg.robot.max_speed_mps, max_turn_rate_degps=cfg.robot.max_turn_rate_degps
    )
    return World(loaded.grid, n_robots, robot, laser, loaded.collisions, cfg.episode.cycle_s)


class WallFollowTask:
    """Follow the wall on the left at delta_w = 0.75 m (Hoare's task).

    ## Action Space
    Discrete(3): 0 forward, 1 turn left, 2 turn right (turns keep a small forward speed), each held for
    ``cycles_per_state`` control cycles (5 x 0.05 s = 0.25 s).

    ## Observation Space
    Discrete(3^regions), 81 for the paper: each laser region's minimum range as LOW (< 0.5 m),
    GOOD (0.5-1.0 m) or HIGH (> 1.0 m), ``s = sum_i class_i 3^i``.

    ## Rewards
    Eq. 3 of the paper (see ``reward.py``): -10 stall, -1 any LOW, +2 reward region GOOD and forward,
    +0.25 reward region GOOD, -1 on leaving the GOOD band, else 0.

    ## Starting State
    A pose from the start sampler: free space ``start_distance_m`` from a wall, the wall on the left,
    heading along it.

    ## Episode End
    Terminated on a stall (the move into an obstacle is undone) or when the reward region has read HIGH
    for ``lost_wall_s`` ("wandering away from the wall"); truncated at ``max_episode_s``.

    ## Arguments
    cfg: the run's config; world: built-in world name or Stage world path; max_episode_s: time cap [s].
    """

    def __init__(self, cfg: Config, world: str, max_episode_s: float) -> None:
        self.cfg = cfg
        self.map = load_map(world, cfg.stage4_obstacle_return)
        self.world = make_world(cfg, self.map)
        self.encoder = StateEncoder(cfg.encoder)
        self.regions = self.encoder.regions
        self.starts = StartSampler(
            self.map.grid, cfg.episode.start_distance_m, cfg.episode.start_tolerance_m, where=world
        )
        _ = self.starts.candidates  # fail now, naming the world, if it has no start pose
        self.n_actions = 3
        self.commands = [self.world.prepare_commands(row[None, :]) for row in action_commands(cfg)]
        self._rewards = reward_table(cfg.reward, self.encoder).tolist()
        self._stall_reward = cfg.reward.stall
        # Plain lists of the encoder's tables: one robot's step indexes them faster than numpy arrays.
        self._reward_class = self.encoder.reward_classes.tolist()
        self._powers = [3**i for i in range(self.encoder.n_regions)]
        self.cycles = cfg.episode.cycles_per_state
        self.state_s = cfg.state_s
        self.max_states = max(1, round(max_episode_s / self.state_s))
        self.lost_states = max(1, math.ceil(cfg.episode.lost_wall_s / self.state_s - 1e-9))
        self._rng: np.random.Generator | None = None
        self.state = 0
        self.steps = 0
        self.distance_m = 0.0
        self._was_good = False
        self._high_run = 0
        self._xy = (0.0, 0.0)
        self._poses = self.world.poses_view

    @property
    def pose(self) -> NDArray[np.float64]:
        """(x [m], y [m], theta [rad]) of the robot."""
        pose: NDArray[np.float64] = self.world.poses[0]
        return pose

    @property
    def sim_s(self) -> float:
        """Simulated time [s] since reset."""
        return self.steps * self.state_s

    def _encode(self, classes: NDArray[np.int8]) -> int:
        return sum(c * p for c, p in zip(classes[0].tolist(), self._powers, strict=True))

    def reset(self, rng: np.random.Generator, pose: NDArray[np.float64] | None = None) -> int:
        """Start an episode at ``pose`` or at a sampled start pose; returns the first state."""
        self._rng = rng
        start = self.starts.sample(rng, 1)[0] if pose is None else np.asarray(pose, dtype=np.float64)
        self.world.set_poses(start[None, :])
        if self.cfg.laser.noise_std_m > 0:
            classes = self.regions.classify_ranges(self.world.scan(rng), self.world.laser.bearings_deg)
        else:
            classes = self.world.classify(self.regions)
        self.state = self._encode(classes)
        self.steps = 0
        self.distance_m = 0.0
        self._was_good = self._reward_class[self.state] == GOOD
        self._high_run = 0  # HIGH readings counted per step: lost after lost_wall_s of steps
        self._xy = (float(start[0]), float(start[1]))
        return self.state

    def step(self, action: int) -> Step:
        """Hold ``action`` for one state (5 cycles), then sense, reward and check the episode's end."""
        stalled_arr, classes = self.world.step_classify(
            self.commands[action], self.cycles, self.regions, self._rng, copy=False
        )
        stalled = bool(stalled_arr[0])
        s2 = self._encode(classes)
        r = self._stall_reward if stalled else self._rewards[s2][action][int(self._was_good)]
        rc = self._reward_class[s2]
        self._was_good = rc == GOOD
        self._high_run = self._high_run + 1 if rc == HIGH else 0
        self.steps += 1
        x, y = self._poses[0, :2].tolist()
        self.distance_m += math.hypot(x - self._xy[0], y - self._xy[1])
        self._xy = (x, y)
        self.state = s2
        if stalled:
            return Step(s2, r, True, False, END_STALL, True)
        if self._high_run >= self.lost_states:
            return Step(s2, r, True, False, END_LOST_WALL, False)
        if self.steps >= self.max_states:
            return Step(s2, r, False, True, END_TIME, False)
        return Step(s2, r, False, False, "", False)
