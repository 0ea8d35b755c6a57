"""What ``wallfollow world`` reports about a map: a JSON-able summary, its text form, and a PNG drawing."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wallfollow.errors import WallfollowError
from wallfollow.sim.maps import LoadedMap, robot_model_for

if TYPE_CHECKING:  # matplotlib itself loads only when a PNG is drawn
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def world_info(loaded: LoadedMap) -> dict[str, Any]:
    """What ``wallfollow world --json`` prints: the map, its robots and lasers, its models (per kind, how
    many went into the laser, sonar and collision layers, and why the others did not), start poses, warnings
    (what cannot be simulated) and notes (what wallfollow simulates its own way).

    Raises:
        WallfollowError: the map has no start pose (no free cell at the start distance from a wall).
    """
    grid = loaded.grid
    path = str(loaded.spec.path)
    start_poses = loaded.start_sampler(where=path).count
    ny, nx = grid.shape
    return {
        "name": loaded.name,
        "path": path,
        "size_m": list(grid.size_m),
        "grid_shape": [ny, nx],
        "resolution_m": grid.resolution_m,
        "bounds_m": list(grid.bounds_m),
        "obstacle_fraction": grid.obstacle_fraction,
        "collision_obstacle_fraction": loaded.body.obstacle_fraction,
        "sonar_obstacle_fraction": loaded.sonar.obstacle_fraction,
        "laser_height_m": loaded.spec.laser_height_m,
        "sonar_height_m": loaded.spec.sonar_height_m,
        "body_z_m": list(loaded.spec.body_z_m),
        "robots": [
            {
                "name": r.name,
                "model": r.model,
                "pose": list(r.pose),
                "lasers": [
                    {
                        "model": las.model,
                        "pose": list(las.pose),
                        "range_max_m": las.range_max_m,
                        "fov_deg": las.fov_deg,
                        "samples": las.samples,
                    }
                    for las in r.lasers
                ],
            }
            for r in loaded.spec.robots
        ],
        "models": loaded.models,
        "start_poses": start_poses,
        "collisions": loaded.collisions,
        "warnings": list(loaded.warnings),
        "notes": list(loaded.notes),
    }


def _format_pose(pose: Sequence[float]) -> str:
    x_m, y_m, theta_deg = pose
    return f"x {x_m:.3f} m, y {y_m:.3f} m, theta {theta_deg:.1f} deg"


def format_world_info(info: dict[str, Any]) -> str:
    """The text form of :func:`world_info`."""
    sx, sy = info["size_m"]
    xmin, ymin, xmax, ymax = info["bounds_m"]
    ny, nx = info["grid_shape"]
    lines = [
        f"world        {info['name']}  ({info['path']})",
        f"extent       {sx:.2f} m x {sy:.2f} m, x [{xmin:.2f}, {xmax:.2f}] m, y [{ymin:.2f}, {ymax:.2f}] m",
        f"grid         {ny} x {nx} cells (ny x nx) at {info['resolution_m']:g} m/cell",
        f"obstacles    {100.0 * info['obstacle_fraction']:.2f} % of cells seen by the laser at "
        f"{info['laser_height_m']:.3g} m, {100.0 * info['sonar_obstacle_fraction']:.2f} % by the sonar at "
        f"{info['sonar_height_m']:.3g} m, {100.0 * info['collision_obstacle_fraction']:.2f} % hit by the "
        "body",
        f"collisions   {'on' if info['collisions'] else 'off (Stage 4 obstacle_return 0)'}",
        f"start poses  {info['start_poses']}",
        f"robots       {len(info['robots'])}",
    ]
    for r in info["robots"]:
        label = r["name"] or "(unnamed)"
        lines.append(f"  {label} [{r['model']}]: {_format_pose(r['pose'])}")
        for las in r["lasers"]:
            lines.append(
                f"    laser {las['model']}: {_format_pose(las['pose'])} (mount),"
                f" range {las['range_max_m']:g} m, fov {las['fov_deg']:g} deg, {las['samples']} samples"
            )
    lines.append(f"models       {sum(m['models'] for m in info['models'].values())}")
    for kind, m in info["models"].items():
        skipped = "; ".join(f"{n} skipped: {why}" for why, n in m["skipped"].items())
        lines.append(
            f"  {kind}: {m['models']}, {m['laser']} seen by the laser, {m['sonar']} by the sonar, "
            f"{m['collision']} hit by the body" + (f"; {skipped}" if skipped else "")
        )
    lines.append(f"warnings     {len(info['warnings'])}")
    lines.extend(f"  {w}" for w in info["warnings"])
    lines.append(f"notes        {len(info['notes'])}")
    lines.extend(f"  {n}" for n in info["notes"])
    return "\n".join(lines)


def draw_world_png(loaded: LoadedMap, out: Path) -> None:
    """Draw the map (obstacles dark), each robot's footprint and heading, axes in metres, to ``out``.

    The file is written under a temporary name in the same directory and renamed into place, so a reader
    never sees half a PNG.
    """
    import matplotlib  # heavy: only when a PNG is asked for

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    grid = loaded.grid
    xmin, ymin, xmax, ymax = grid.bounds_m
    sx, sy = grid.size_m
    fig = Figure(figsize=(min(16.0, 2.0 + 0.4 * sx), min(12.0, 1.5 + 0.4 * sy)), dpi=100)
    ax = fig.add_subplot()
    ax.imshow(
        grid.occupied,
        origin="lower",
        extent=(xmin, xmax, ymin, ymax),
        cmap="gray_r",
        vmin=0,
        vmax=1.6,  # obstacles dark grey, free space white
        interpolation="nearest",
    )
    _draw_robots(ax, loaded, arrow_m=max(0.5, 0.03 * max(sx, sy)))
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    robots = len(loaded.spec.robots)
    ax.set_title(f"{loaded.name}: {sx:.1f} m x {sy:.1f} m, {robots} robot{'' if robots == 1 else 's'}")
    fig.tight_layout()
    _save_png(fig, out)


def _draw_robots(ax: Axes, loaded: LoadedMap, arrow_m: float) -> None:
    """Each robot's footprint (red), a heading arrow ``arrow_m`` long (blue) and its name."""
    for robot in loaded.spec.robots:
        x_m, y_m, theta_deg = robot.pose
        theta = math.radians(theta_deg)
        c, s = math.cos(theta), math.sin(theta)
        fp = robot_model_for(robot).footprint
        px = x_m + c * fp[:, 0] - s * fp[:, 1]
        py = y_m + s * fp[:, 0] + c * fp[:, 1]
        ax.fill(
            np.append(px, px[0]), np.append(py, py[0]), facecolor="tab:red", edgecolor="darkred", alpha=0.8
        )
        ax.arrow(x_m, y_m, arrow_m * c, arrow_m * s, width=0.04, color="tab:blue", length_includes_head=True)
        if robot.name:
            ax.annotate(robot.name, (x_m, y_m), xytext=(4, 4), textcoords="offset points", fontsize=7)


def _umask() -> int:
    """The process's file-mode creation mask (read by setting it, then set back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _save_png(fig: Figure, out: Path) -> None:
    """``fig`` as a PNG at ``out``, written under a temporary name and renamed into place."""
    out = out.expanduser()
    directory = out.parent if str(out.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise WallfollowError(f"cannot write the PNG: {exc.strerror or exc}", str(out)) from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 -> what open() would give, e.g. 0644
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png")
        os.replace(tmp_name, out)
    except OSError as exc:
        raise WallfollowError(f"cannot write the PNG: {exc.strerror or exc}", str(out)) from None
    finally:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
