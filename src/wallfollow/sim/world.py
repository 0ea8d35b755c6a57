"""World: an occupancy grid, N robots of one model and their lasers; it owns time and ray tracing."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.errors import WallfollowError
from wallfollow.sim import _kernels
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions
from wallfollow.sim.robot import RobotModel
from wallfollow.sim.sonar import SonarRegion

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
ClassArray = NDArray[np.int8]
IndexArray = NDArray[np.int64]

CYCLE_S = 0.05  # one control cycle [s]: Player's 20 Hz robot.Read()


class Commands:
    """Commands (N, 2) of (v [m/s], omega [rad/s]) already validated and clipped by a World."""

    __slots__ = ("array",)

    def __init__(self, array: FloatArray) -> None:
        self.array = array


class World:
    """N robots in one map, stepped in lockstep as Stage does: move (stall on collision), then sense.

    Args:
        grid: what the laser sees.
        n_robots: how many robots (independent: robots do not collide with each other).
        robot: body and velocity limits.
        laser: the laser every robot carries.
        collisions: False reproduces stock Stage 4 floorplans (``obstacle_return 0``): robots pass
            through walls, which lasers still see.
        cycle_s: control cycle [s].
        body_grid: what the robot's body collides with, on the frame of ``grid`` (None: ``grid``); a
            table's top may be above the laser, its legs in the way of the body.
        sonar: transducers of the Pioneer's sonar ring read as one more region (near / clear, or between
            with its ``clear_m``), the last column of the classes (None: none; the fast path then runs the
            laser's code alone). It needs a noise-free laser (its class comes from the fast path).
        sonar_grid: what the sonar sees, on the frame of ``grid`` (None: ``grid``); its rays run lower
            than the laser's and meet another Pioneer's 0.22 m body, which the laser passes over.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        n_robots: int = 1,
        robot: RobotModel | None = None,
        laser: LaserSpec | None = None,
        collisions: bool = True,
        cycle_s: float = CYCLE_S,
        body_grid: OccupancyGrid | None = None,
        sonar: SonarRegion | None = None,
        sonar_grid: OccupancyGrid | None = None,
    ) -> None:
        if n_robots < 1:
            raise WallfollowError(f"a world needs at least one robot, got {n_robots}")
        if not cycle_s > 0:
            raise WallfollowError(f"cycle_s must be positive, got {cycle_s}")
        body = grid if body_grid is None else body_grid
        heard = grid if sonar_grid is None else sonar_grid
        for name, layer in (("body", body), ("sonar", heard)):
            same_frame = layer.shape == grid.shape and layer.origin_m == grid.origin_m
            if not (same_frame and layer.resolution_m == grid.resolution_m):
                raise WallfollowError(
                    f"the {name} layer must have the laser layer's shape, resolution and origin"
                )
        self.grid = grid
        self.body_grid = body
        self.sonar_grid = heard
        self.robot = robot or RobotModel()
        self.laser = laser or LaserSpec()
        if sonar is not None and self.laser.noise_std_m > 0:
            raise WallfollowError(
                "a sonar region needs a noise-free laser (its class comes from the fast path)"
            )
        self.sonar = sonar
        # The kernels' sonar group: the sonar layer's free radius (on the laser layer's frame), then the
        # transducers' (SonarRegion.kernel_args). Only a world with a sonar computes that layer's field.
        self._sonar = None if sonar is None else (heard.free_radius, *sonar.kernel_args())
        self.collisions = collisions
        self.cycle_s = float(cycle_s)
        self.max_substep_m = grid.resolution_m / 2.0  # no footprint point moves more than this per sub-step
        self._free = grid.free_radius
        self._res = float(grid.resolution_m)
        self._ox, self._oy = (float(v) for v in grid.origin_m)
        self._footprint = self.robot.footprint
        self._radius_m = self.robot.radius_m
        self._mount = self.laser.mount
        self._poses = np.zeros((n_robots, 3))
        self._stalled = np.zeros(n_robots, dtype=np.bool_)
        self._regions: RangeRegions | None = None
        self._region_of_beam = np.zeros(0, dtype=np.int64)
        self._classes = np.zeros((n_robots, 0), dtype=np.int8)
        self._region_min = np.empty(0)
        self._beam_cos = self.laser.beam_cos
        self._beam_sin = self.laser.beam_sin
        self._max_range_m = float(self.laser.max_range_m)
        self._noisy = self.laser.noise_std_m > 0
        self._all = np.arange(n_robots, dtype=np.int64)
        # Kernel arguments in the groups every kernel takes them: map, body, laser beams. The laser traces
        # ``_map``; the body moves and collides in ``_body_map`` (the same arrays when the layers agree).
        self._map = (self._free, self._res, self._ox, self._oy)
        self._body_map = (body.free_radius, self._res, self._ox, self._oy)
        self._body = (self._footprint, self._radius_m, self.max_substep_m, self.collisions)
        self._beams = (self._mount, self._beam_cos, self._beam_sin)

    @property
    def n_robots(self) -> int:
        return int(self._poses.shape[0])

    @property
    def poses(self) -> FloatArray:
        """Poses (N, 3): x [m], y [m], theta [rad] in [-pi, pi). A copy."""
        return self._poses.copy()

    @property
    def poses_view(self) -> FloatArray:
        """Poses (N, 3) as a read-only view: no copy, for hot loops. It changes as the world steps."""
        view = self._poses.view()
        view.flags.writeable = False
        return view

    @property
    def stalled(self) -> BoolArray:
        """Whether each robot stalled in its last step. A copy."""
        return self._stalled.copy()

    def set_poses(self, poses: FloatArray, index: int | slice | IndexArray | None = None) -> None:
        """Place robots (all, or those at ``index``) at poses (k, 3) without moving through space."""
        target = self._poses if index is None else self._poses[index]
        arr = np.array(poses, dtype=np.float64).reshape(target.shape)
        if not np.isfinite(arr).all():
            raise WallfollowError("robot poses must be finite")
        arr[..., 2] = (arr[..., 2] + np.pi) % (2 * np.pi) - np.pi  # the placed robots' headings only
        if index is None:
            self._poses[...] = arr
        else:
            self._poses[index] = arr

    def prepare_commands(self, commands: FloatArray) -> Commands:
        """Validate and clip commands (N, 2) once, for reuse in hot loops without re-checking."""
        return Commands(self._commands(commands))

    def _commands(self, commands: FloatArray | Commands) -> FloatArray:
        if isinstance(commands, Commands):
            if commands.array.shape[0] != self.n_robots:
                raise WallfollowError(
                    f"commands are for {commands.array.shape[0]} robots, not {self.n_robots}"
                )
            return commands.array
        cmd = np.asarray(commands, dtype=np.float64)
        if cmd.shape != (self.n_robots, 2) or not np.isfinite(cmd).all():
            raise WallfollowError(f"commands must be finite, shape ({self.n_robots}, 2), got {cmd.shape}")
        return np.ascontiguousarray(self.robot.clip(cmd))

    def step(self, commands: FloatArray | Commands, cycles: int = 1) -> BoolArray:
        """Hold each robot's command (v [m/s], omega [rad/s]) for ``cycles`` cycles; returns stall flags."""
        cmd = self._commands(commands)
        _kernels.move(
            *self._body_map, self._poses, cmd, self.cycle_s, int(cycles), *self._body, self._stalled
        )
        return self._stalled.copy()

    def scan(
        self,
        rng: np.random.Generator | Sequence[np.random.Generator] | None = None,
        robots: IndexArray | None = None,
    ) -> FloatArray:
        """Full scans [m] of all robots (N, beams), or of those at ``robots`` (k, beams), in that order.

        A noisy laser (noise_std_m > 0) adds Gaussian noise from ``rng``: one Generator for all rows, or
        one Generator per returned row, so that each robot's noise can come from its own stream.
        """
        out = np.empty((self.n_robots, self.laser.beams))
        _kernels.scan(*self._map, self._poses, *self._beams, self._max_range_m, out)
        if robots is not None:
            out = out[self._robots(robots)]
        if self.laser.noise_std_m > 0:
            std = self.laser.noise_std_m
            if rng is None:
                raise WallfollowError("a noisy laser needs a random Generator to scan")
            if isinstance(rng, np.random.Generator):
                out += rng.normal(0.0, std, out.shape)
            else:
                if len(rng) != out.shape[0]:
                    raise WallfollowError(
                        f"need one Generator per scanned robot ({out.shape[0]}), got {len(rng)}"
                    )
                for row, gen in zip(out, rng, strict=True):
                    row += gen.normal(0.0, std, row.shape)
            np.clip(out, 0.0, self.laser.max_range_m, out=out)
        return out

    def scan_at(self, poses: FloatArray) -> FloatArray:
        """Noise-free full scans [m] (k, beams) at poses (k, 3) taken as given; the robots stay put."""
        arr = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 3))
        if not np.isfinite(arr).all():
            raise WallfollowError("scan poses must be finite")
        out = np.empty((arr.shape[0], self.laser.beams))
        _kernels.scan(*self._map, arr, *self._beams, self._max_range_m, out)
        return out

    def trace(self, pose: FloatArray, commands: FloatArray, cycles: int) -> tuple[FloatArray, BoolArray]:
        """Poses (k * cycles, 3) after every control cycle of holding each command (k, 2) in turn for
        ``cycles`` cycles from ``pose``, and whether each cycle stalled; the robots stay put.

        Cycle by cycle it is bit for bit ``step(command, cycles)`` from ``pose``: the kernel carries the
        pose from cycle to cycle as it is stored, and ``pose`` is used as given (not wrapped again), so a
        rollout's per-state poses are reproduced exactly and the cycles between them are filled in.
        """
        table = np.asarray(commands, dtype=np.float64).reshape(-1, 2)
        p = np.array(pose, dtype=np.float64).reshape(1, 3)
        if not (np.isfinite(table).all() and np.isfinite(p).all()):
            raise WallfollowError("a trace needs a finite pose and finite commands")
        if cycles < 1:
            raise WallfollowError(f"a trace needs at least one cycle per command, got {cycles}")
        table = self.robot.clip(table)
        cmd = np.zeros((1, 2))
        out = np.empty((table.shape[0] * cycles, 3))
        stalled = np.zeros(out.shape[0], dtype=np.bool_)
        flag = np.zeros(1, dtype=np.bool_)
        for k in range(table.shape[0]):
            cmd[0] = table[k]
            for j in range(cycles):
                _kernels.move(*self._body_map, p, cmd, self.cycle_s, 1, *self._body, flag)
                out[k * cycles + j] = p[0]
                stalled[k * cycles + j] = flag[0]
        return out, stalled

    def _use_regions(self, regions: RangeRegions) -> None:
        if regions is not self._regions:
            rob = regions.region_of_beam(self.laser.bearings_deg)
            missing = sorted(set(range(regions.n_regions)) - set(rob.tolist()))
            if missing:
                raise WallfollowError(f"laser regions {[m + 1 for m in missing]} contain no beam")
            self._regions, self._region_of_beam = regions, rob
            self._classes = np.empty((self.n_robots, self.n_classes(regions)), dtype=np.int8)
            self._region_min = np.empty(self.n_classes(regions))  # the fast path's scratch

    def n_classes(self, regions: RangeRegions) -> int:
        """Columns of the classes: the laser's regions, and the sonar's last if there is one."""
        return regions.n_regions + (0 if self.sonar is None else 1)

    @property
    def sonar_args(self) -> tuple[Any, ...] | None:
        """The kernels' sonar group: (the sonar layer's free radius, *``SonarRegion.kernel_args``), None
        without a sonar."""
        return self._sonar

    def sonar_scan(self, poses: FloatArray | None = None) -> FloatArray:
        """Full readings [m] (k, transducers) of the sonar region's transducers at poses (k, 3), or at the
        robots' poses, traced in the sonar layer; the robots stay put."""
        if self.sonar is None or self._sonar is None:
            raise WallfollowError("this world has no sonar")
        arr = self._poses if poses is None else np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        arr = np.ascontiguousarray(arr)
        if not np.isfinite(arr).all():
            raise WallfollowError("sonar poses must be finite")
        free, origins, cos, sin, _, max_range_m = self._sonar[:6]
        out = np.empty((arr.shape[0], origins.shape[0]))
        one = np.empty((arr.shape[0], 1))
        heard = (free, self._res, self._ox, self._oy)
        for k in range(origins.shape[0]):  # each transducer a one-beam laser at its own pose
            _kernels.scan(*heard, arr, origins[k], cos[k : k + 1], sin[k : k + 1], max_range_m, one)
            out[:, k] = one[:, 0]
        floored: FloatArray = np.maximum(out, self.sonar.min_range_m)
        return floored

    def _robots(self, robots: IndexArray | None) -> IndexArray:
        if robots is None:
            return self._all
        idx = np.asarray(robots)
        if idx.dtype != np.int64 or idx.ndim != 1:
            raise WallfollowError(f"robot indices must be a 1-d int64 array, got {idx.dtype} {idx.shape}")
        if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= self.n_robots):
            raise WallfollowError(f"robot indices must be in [0, {self.n_robots}), got {idx.tolist()}")
        return idx

    def classify(self, regions: RangeRegions, robots: IndexArray | None = None) -> ClassArray:
        """Range class of each region's minimum range (N, regions), by the fast path (noise-free laser),
        and the sonar's class (0 clear, 1 near, 2 between with hysteresis) as a last column if the world has
        a sonar.

        With ``robots`` (indices), only their rows are computed; the other rows are 0.
        """
        self._use_regions(regions)
        if self.laser.noise_std_m > 0:
            raise WallfollowError(
                "the fast state path needs a noise-free laser; use scan() and classify_ranges"
            )
        out = np.zeros((self.n_robots, self.n_classes(regions)), dtype=np.int8)
        low, high = regions.low_m, regions.high_m
        # A step of no cycles only senses (and leaves the poses alone): one kernel less to compile.
        stalled = np.zeros(self.n_robots, dtype=np.bool_)
        _kernels.step_and_classify(
            self._body_map[0], *self._map, self._poses, np.zeros((self.n_robots, 2)), self.cycle_s, 0,
            *self._body, *self._beams, self._region_of_beam, self._max_range_m, low, high, self._sonar,
            self._robots(robots), stalled, out, self._region_min,
        )  # fmt: skip
        return out

    def step_classify(
        self,
        commands: FloatArray | Commands,
        cycles: int,
        regions: RangeRegions,
        rng: np.random.Generator | None = None,
        copy: bool = True,
        robots: IndexArray | None = None,
    ) -> tuple[BoolArray, ClassArray]:
        """``step`` then each region's range class, in one kernel call when the laser is noise-free.

        With ``robots`` (indices, noise-free laser only) only those robots move and sense: the others
        stay parked and their rows of the outputs are stale. With ``copy=False`` the returned arrays are
        the world's own buffers, valid until the next step (for hot loops).
        """
        if self._noisy:
            if robots is not None:
                raise WallfollowError("stepping a subset of robots needs a noise-free laser")
            stalled = self.step(commands, cycles)
            return stalled, regions.classify_ranges(self.scan(rng), self.laser.bearings_deg)
        cmd = self._commands(commands)
        if regions is not self._regions:
            self._use_regions(regions)
        classes = self._classes
        _kernels.step_and_classify(
            self._body_map[0], *self._map, self._poses, cmd, self.cycle_s, int(cycles), *self._body,
            *self._beams, self._region_of_beam, self._max_range_m, regions.low_m, regions.high_m,
            self._sonar, self._robots(robots), self._stalled, classes, self._region_min,
        )  # fmt: skip
        if copy:
            return self._stalled.copy(), classes.copy()
        return self._stalled, classes

    def kernel_args(self, regions: RangeRegions) -> tuple[Any, ...]:
        """The arguments of :func:`step_and_classify` in its groups, for a compiled loop of a higher layer
        that steps and senses these robots itself: (map, body, beams, sensing, poses, stalled, classes,
        cycle_s), the map group being (laser layer, body layer, res, origin x, origin y). The arrays are the
        world's own; the loop changes poses, stall flags and classes in place.
        """
        self._use_regions(regions)
        sensing = (self._region_of_beam, self._max_range_m, float(regions.low_m), float(regions.high_m))
        layers = (self._free, self._body_map[0], self._res, self._ox, self._oy)
        return (
            layers, self._body, self._beams, sensing, self._poses, self._stalled, self._classes, self.cycle_s,
        )  # fmt: skip

    def collides(self, poses: FloatArray) -> BoolArray:
        """Whether the footprint at each pose (k, 3) touches an obstacle of the body layer."""
        arr = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 3))
        out = np.empty(arr.shape[0], dtype=np.bool_)
        _kernels.collides(*self._body_map, arr, self._footprint, self._radius_m, out)
        return out
