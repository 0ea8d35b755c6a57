"""The wall-following problem: the paper's encoder, reward and episode rules on a simulated world.

``WallFollowTasks`` holds N robots on one map, each in its own episode, and applies the rules to any
subset of them in array operations: training many seeds in lockstep, the vector env and batched
evaluation all use it. ``WallFollowTask`` is one robot of it with a scalar interface, for the single
Gymnasium env, the viewer and hand-driven tests: the rules exist once.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import Config
from wallfollow.sim.laser import LaserSpec
from wallfollow.sim.maps import LoadedMap, load_map
from wallfollow.sim.robot import RobotModel
from wallfollow.sim.sonar import BETWEEN
from wallfollow.sim.starts import StartSampler
from wallfollow.sim.world import Commands, World
from wallfollow.task import _kernels
from wallfollow.task._kernels import LOST_WALL, RUNNING, STALL, TIME
from wallfollow.task.encoding import GOOD, HIGH, StateEncoder
from wallfollow.task.reward import reward_table

__all__ = [
    "ENDS",
    "LOST_WALL",
    "RUNNING",
    "STALL",
    "TIME",
    "Step",
    "Steps",
    "WallFollowTask",
    "WallFollowTasks",
]

END_STALL, END_LOST_WALL, END_TIME = "stall", "lost_wall", "time"
ENDS = ("", END_STALL, END_LOST_WALL, END_TIME)  # indexed by the end codes RUNNING, STALL, LOST_WALL, TIME

IndexArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Step:
    """What one state transition of one robot returns."""

    state: int
    reward: float
    terminated: bool  # stall or wall lost: no bootstrapping
    truncated: bool  # time cap: bootstrap from the next state
    end: str  # "" while the episode runs, else END_STALL, END_LOST_WALL or END_TIME
    stalled: bool


@dataclass(frozen=True, slots=True)
class Steps:
    """What one state transition of k robots returns, row j for the j-th robot stepped."""

    states: NDArray[np.int64]
    rewards: NDArray[np.float64]
    ends: NDArray[np.int8]  # RUNNING, STALL, LOST_WALL or TIME
    terminated: NDArray[np.bool_]  # stall or wall lost: no bootstrapping
    n_done: int = 0  # how many episodes ended


def action_commands(cfg: Config) -> NDArray[np.float64]:
    """(actions, 2) table of (v [m/s], omega [rad/s]): forward, turn left, turn right, then each extra
    action of ``actions.extra_mps`` / ``extra_degps``."""
    a = cfg.actions
    w = math.radians(a.turn_degps)
    extra = [[v, math.radians(d)] for v, d in zip(a.extra_mps or (), a.extra_degps or (), strict=True)]
    return np.array([[a.forward_mps, 0.0], [a.turn_mps, w], [a.turn_mps, -w], *extra])


def make_world(cfg: Config, loaded: LoadedMap, n_robots: int = 1) -> World:
    """The simulated world for a config: Pioneer 3DX with the configured limits, laser and sonar region."""
    lz = cfg.laser
    laser = LaserSpec(
        lz.fov_deg, lz.beams, lz.max_range_m, lz.mount_x_m, lz.mount_y_m, lz.mount_yaw_deg, lz.noise_std_m
    )
    robot = RobotModel(
        max_speed_mps=cfg.robot.max_speed_mps, max_turn_rate_degps=cfg.robot.max_turn_rate_degps
    )
    return World(
        loaded.grid,
        n_robots,
        robot,
        laser,
        loaded.collisions,
        cfg.episode.cycle_s,
        body_grid=loaded.body_grid,
        sonar=StateEncoder(cfg.encoder).sonar,
        sonar_grid=loaded.sonar_grid,
    )


@functools.lru_cache(maxsize=32)
def _start_sampler(loaded: LoadedMap, distance_m: float, tolerance_m: float, world: str) -> StartSampler:
    """The start sampler of a map, its candidates found once (they take a tenth of a second on a large map;
    the sampler is immutable, so tasks share it). Fails, naming the world, if it has no start pose."""
    sampler = loaded.start_sampler(distance_m, tolerance_m, where=world)
    _ = sampler.candidates
    return sampler


class WallFollowTasks:
    """N robots following the wall on their left at delta_w = 0.75 m (Hoare's task), each in its own
    episode.

    ## Action Space
    Discrete(3): 0 forward, 1 turn left, 2 turn right (turns keep a small forward speed), each held for
    ``cycles_per_state`` control cycles (5 x 0.05 s = 0.25 s); Discrete(3 + k) with k extra actions
    (``actions.extra_mps``, ours), 3 + i the i-th.

    ## Observation Space
    Discrete(3^regions), 81 for the paper: each laser region's minimum range as LOW (< 0.5 m),
    GOOD (0.5-1.0 m) or HIGH (> 1.0 m), ``s = sum_i class_i 3^i``; twice that with ``encoder.sonar``, the
    sonar region's near (1) or clear (0) the highest digit, of weight 3^regions; with
    ``encoder.sonar_clear_m`` it stays near until the transducers read above that (clear at a reset).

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
    cfg: the run's config; world: built-in world name or Stage world path; max_episode_s: time cap [s];
    n_robots: how many independent robots (they do not see or hit each other); on: a task of the same
    config and world whose map and start poses this one shares instead of loading its own (a probe with
    another time cap: a generated map and its start poses take a tenth of a second to build).

    Robots are addressed by index arrays (int64); every random draw of robot i (its start pose, its laser
    noise) comes from ``rngs[i]``, so a robot's episode does not depend on which others step with it.
    """

    def __init__(
        self,
        cfg: Config,
        world: str,
        max_episode_s: float,
        n_robots: int = 1,
        on: WallFollowTasks | None = None,
    ) -> None:
        self.cfg = cfg
        self.world_name = world
        if on is None:
            self.map = load_map(world, cfg.stage4_obstacle_return, cfg.world_resolution_m(world))
            distance_m, tolerance_m = cfg.episode.start_distance_m, cfg.episode.start_tolerance_m
            self.starts = _start_sampler(self.map, distance_m, tolerance_m, world)
        elif on.cfg != cfg or on.world_name != world:
            raise ValueError("a task shares the map of a task of its own config and world only")
        else:
            self.map, self.starts = on.map, on.starts
        self.world = make_world(cfg, self.map, n_robots)
        self.n_robots = n_robots
        self.encoder = StateEncoder(cfg.encoder)
        self.regions = self.encoder.regions
        self.n_actions = cfg.actions.n_actions
        self.commands = self.world.prepare_commands(np.zeros((n_robots, 2))).array  # every robot's
        self._table = self.world.robot.clip(action_commands(cfg))
        self.rewards = reward_table(cfg.reward, self.encoder, self.n_actions)  # [state, action, was_good]
        self.stall_reward = cfg.reward.stall
        self.cycles = cfg.episode.cycles_per_state
        self.state_s = cfg.state_s
        self.max_states = max(1, round(max_episode_s / self.state_s))
        self.lost_states = max(1, math.ceil(cfg.episode.lost_wall_s / self.state_s - 1e-9))
        self._noisy = cfg.laser.noise_std_m > 0
        self.states = np.zeros(n_robots, dtype=np.int64)
        self.steps = np.zeros(n_robots, dtype=np.int64)
        self.distance_m = np.zeros(n_robots)
        self.was_good = np.zeros(n_robots, dtype=np.bool_)
        self.high_run = np.zeros(n_robots, dtype=np.int64)  # HIGH readings in a row, counted per step
        self._xy = np.zeros((n_robots, 2))
        # The kernels' own (writable) poses: the compiled rules read them, with the types the compiled
        # episodes pass, so each rule compiles once (a read-only view would be another signature).
        self._kernel_poses = self.world.kernel_args(self.regions)[4]
        self._powers = self.encoder.powers
        self._noisy_classes = np.zeros((n_robots, self.encoder.n_regions), dtype=np.int8)
        # The rules' constants and each robot's episode so far, as the compiled rules take them.
        self._rules = (
            self._powers, self.encoder.reward_classes, self.rewards, float(self.stall_reward), GOOD, HIGH,
            self.lost_states, self.max_states, self.encoder.held_column, BETWEEN,
        )  # fmt: skip
        self._tracks = (self.was_good, self.high_run, self.steps, self.states, self._xy, self.distance_m)

    @property
    def noisy(self) -> bool:
        """Whether the laser adds noise (then states come from full scans, not the fast path)."""
        return self._noisy

    def kernel_args(self) -> tuple[Any, ...]:
        """Everything a compiled episode loop (``run/_kernels``) needs to step these robots by the task's
        rules: the world's kernel groups (``World.kernel_args``), then the commands buffer, the action table
        (actions, 2), control cycles per state, the rules, the tracks, the sonar group (None: no sonar)
        and scratch (an index buffer (1,), one full scan (1, beams), the regions' minima), so that the
        loop allocates nothing. The arrays are the task's and the world's own, changed in place."""
        world = self.world.kernel_args(self.regions)
        sonar = self.world.sonar_args
        beams, regions = self.world.laser.beams, self.world.n_classes(self.regions)
        scratch = (np.empty(1, np.int64), np.empty((1, beams)), np.empty(regions))
        return (*world, self.commands, self._table, self.cycles, self._rules, self._tracks, sonar, scratch)

    def _sense(self, robots: IndexArray, rngs: Sequence[np.random.Generator]) -> NDArray[np.int8]:
        """Region classes of ``robots`` where they stand, in their rows of an (N, regions) array."""
        if self._noisy:
            scans = self.world.scan([rngs[i] for i in robots.tolist()], robots)
            classes = self._noisy_classes
            classes[robots] = self.regions.classify_ranges(scans, self.world.laser.bearings_deg)
            return classes
        # A step of no cycles only senses: the kernel of the steps, so there is one less to compile.
        _, classes = self.world.step_classify(
            Commands(self.commands), 0, self.regions, copy=False, robots=robots
        )
        return classes

    def reset(
        self,
        robots: IndexArray,
        rngs: Sequence[np.random.Generator],
        poses: NDArray[np.float64] | None = None,
    ) -> NDArray[np.int64]:
        """Start episodes of ``robots`` at ``poses`` (k, 3) or at start poses drawn from each one's
        generator; returns their first states."""
        if poses is None:
            poses = np.stack([self.starts.sample(rngs[i], 1)[0] for i in robots.tolist()])
        self.world.set_poses(np.asarray(poses, dtype=np.float64).reshape(-1, 3), robots)
        classes = self._sense(robots, rngs)
        _kernels.begin_tracks(robots, classes, self._kernel_poses, self._rules, self._tracks)
        return self.states[robots]

    def step(
        self, robots: IndexArray, actions: NDArray[np.int64], rngs: Sequence[np.random.Generator]
    ) -> Steps:
        """Hold each robot's action for one state (5 cycles), then sense, reward and check the end.

        ``robots`` are distinct indices in increasing order; ``actions[j]`` is robot ``robots[j]``'s.
        """
        every = robots.size == self.n_robots  # all robots, in order: views instead of gathers
        cmd = self.commands
        if self._noisy:  # all robots move (the others with zero commands), each scans with its own noise
            cmd.fill(0.0)
            cmd[robots] = self._table[actions]
            stalled = self.world.step(Commands(cmd), self.cycles)
            scans = self.world.scan([rngs[i] for i in robots.tolist()], robots)
            classes = self._noisy_classes
            classes[robots] = self.regions.classify_ranges(scans, self.world.laser.bearings_deg)
        else:
            cmd[slice(None) if every else robots] = self._table[actions]
            stalled, classes = self.world.step_classify(
                Commands(cmd), self.cycles, self.regions, copy=False, robots=None if every else robots
            )
        k = robots.size
        states, rewards, ends = np.empty(k, dtype=np.int64), np.empty(k), np.empty(k, dtype=np.int8)
        n_done = _kernels.task_rules(
            robots,
            actions,
            classes,
            stalled,
            self._kernel_poses,
            self._rules,
            self._tracks,
            states,
            rewards,
            ends,
        )
        return Steps(states, rewards, ends, (ends == STALL) | (ends == LOST_WALL), int(n_done))


class WallFollowTask:
    """One robot of ``WallFollowTasks`` with a scalar interface (same rules, same numbers)."""

    def __init__(
        self, cfg: Config, world: str, max_episode_s: float, on: WallFollowTasks | None = None
    ) -> None:
        self.tasks = WallFollowTasks(cfg, world, max_episode_s, 1, on)
        self.cfg = cfg
        self.map = self.tasks.map
        self.world = self.tasks.world
        self.encoder = self.tasks.encoder
        self.regions = self.tasks.regions
        self.starts = self.tasks.starts
        self.n_actions = self.tasks.n_actions
        self.state_s = self.tasks.state_s
        self.max_states = self.tasks.max_states
        self.lost_states = self.tasks.lost_states
        self._one = np.zeros(1, dtype=np.int64)
        self._rngs: list[np.random.Generator] = [np.random.default_rng(0)]

    @property
    def pose(self) -> NDArray[np.float64]:
        """(x [m], y [m], theta [rad]) of the robot."""
        pose: NDArray[np.float64] = self.world.poses[0]
        return pose

    @property
    def state(self) -> int:
        return int(self.tasks.states[0])

    @property
    def steps(self) -> int:
        return int(self.tasks.steps[0])

    @property
    def sim_s(self) -> float:
        """Simulated time [s] since reset."""
        return self.steps * self.state_s

    @property
    def distance_m(self) -> float:
        return float(self.tasks.distance_m[0])

    def reset(self, rng: np.random.Generator, pose: NDArray[np.float64] | None = None) -> int:
        """Start an episode at ``pose`` or at a sampled start pose; returns the first state."""
        self._rngs[0] = rng
        poses = None if pose is None else np.asarray(pose, dtype=np.float64).reshape(1, 3)
        return int(self.tasks.reset(self._one, self._rngs, poses)[0])

    def step(self, action: int) -> Step:
        """Hold ``action`` for one state (5 cycles), then sense, reward and check the episode's end."""
        out = self.tasks.step(self._one, np.array([action], dtype=np.int64), self._rngs)
        end = int(out.ends[0])
        return Step(
            int(out.states[0]), float(out.rewards[0]), end in (STALL, LOST_WALL), end == TIME, ENDS[end],
            end == STALL,
        )  # fmt: skip
