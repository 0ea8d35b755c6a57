"""ROS ``map_server`` maps: the YAML most SLAM tools write, and its PGM/PNG image, as wallfollow's cells.

The YAML gives ``image`` (relative to the YAML), ``resolution`` [m/pixel], ``origin`` [x, y, yaw] (the pose
of the image's lower-left corner; the yaw is honoured), ``negate``, ``occupied_thresh``, ``free_thresh`` and
``mode``, read as nav2's map_server reads them: a pixel's shade is the mean of its colour channels (in
``trinary`` mode its alpha too), its occupancy ``1 - shade`` (``shade`` with ``negate``).

- ``trinary`` (the default): occupancy above ``occupied_thresh`` is occupied, below ``free_thresh`` free,
  anything between unknown;
- ``scale``: the same, and a pixel that is not opaque is unknown (map_server's values between the thresholds
  are unknown here: a wallfollow cell is an obstacle or it is not);
- ``raw``: the pixel value is the occupancy in percent; the thresholds apply to it, and values above 100
  are unknown.

Unknown cells are obstacles, so a robot never drives into the unmapped; ``unknown_cells: free`` in the YAML
(a wallfollow key, which map_server ignores) makes them free. Each pixel is one cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.raster import convex_cells, pixel_quads

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MODES = ("trinary", "scale", "raw")
_UNKNOWN_POLICIES = ("obstacle", "free")
_MAX_YAML_BYTES = 1_000_000
_MAX_PIXELS = 100_000_000


@dataclass(frozen=True)
class MapServerMap:
    """A map_server map read into cells.

    Attributes:
        grid: obstacles (occupied cells, and unknown ones unless the YAML says ``unknown_cells: free``).
        occupied, free, unknown: how many pixels of the image are of each kind.
        notes: what wallfollow did its own way (unknown cells, the origin's yaw).
    """

    path: Path
    grid: OccupancyGrid
    occupied: int
    free: int
    unknown: int
    notes: tuple[str, ...]


def is_map_server_yaml(path: Path) -> bool:
    """A map_server map is named by its YAML."""
    return path.suffix.lower() in (".yaml", ".yml")


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise WallfollowError(f"cannot read {path}: {exc.strerror or exc}", str(path)) from None
    if len(data) > _MAX_YAML_BYTES:
        raise WallfollowError("a map_server YAML this large is not a map description", str(path))
    try:
        doc = yaml.safe_load(data)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise WallfollowError(f"not valid YAML: {getattr(exc, 'problem', None) or exc}", where) from None
    if not isinstance(doc, dict):
        raise WallfollowError(
            "a map_server YAML must be a mapping of keys (image, resolution, ...)", str(path)
        )
    return doc


def _number(doc: dict[str, Any], key: str, path: Path) -> float:
    if key not in doc:
        raise WallfollowError(f"map_server YAML needs {key!r}", str(path))
    return _finite(doc[key], key, path)


def _finite(value: object, key: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise WallfollowError(f"{key} must be finite numbers, got {value!r}", str(path))
    return float(value)


def _settings(doc: dict[str, Any], path: Path) -> dict[str, Any]:
    """The YAML's keys checked: every failure names the key."""
    image = doc.get("image")
    if not isinstance(image, str) or not image:
        raise WallfollowError("map_server YAML needs 'image': the file name of the map's picture", str(path))
    resolution = _number(doc, "resolution", path)
    if not resolution > 0.0:
        raise WallfollowError(
            f"resolution must be a positive number of metres, got {resolution!r}", str(path)
        )
    origin = doc.get("origin")
    if not (isinstance(origin, list) and len(origin) == 3):
        raise WallfollowError(f"origin must be [x, y, yaw], got {origin!r}", str(path))
    origin_values = [_finite(v, "origin", path) for v in origin]
    negate = doc.get("negate")
    if negate not in (0, 1, True, False):
        raise WallfollowError(f"map_server YAML needs 'negate' 0 or 1, got {negate!r}", str(path))
    occupied = _number(doc, "occupied_thresh", path)
    free = _number(doc, "free_thresh", path)
    if not 0.0 <= free <= occupied <= 1.0:
        raise WallfollowError(
            f"thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, got {free} and {occupied}",
            str(path),
        )
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise WallfollowError(f"mode must be one of {', '.join(MODES)}, got {mode!r}", str(path))
    unknown = doc.get("unknown_cells", "obstacle")
    if unknown not in _UNKNOWN_POLICIES:
        raise WallfollowError(f"unknown_cells must be 'obstacle' or 'free', got {unknown!r}", str(path))
    return {
        "image": (path.parent / image) if not Path(image).is_absolute() else Path(image),
        "resolution": resolution,
        "origin": tuple(origin_values),
        "negate": bool(negate),
        "occupied": occupied,
        "free": free,
        "mode": mode,
        "unknown_free": unknown == "free",
    }


def _channels(path: Path, where: str) -> tuple[FloatArray, FloatArray | None]:
    """The image's colour channels as shades in [0, 1] (H, W, C), and its alpha (H, W) if it has one."""
    try:
        with Image.open(path) as opened:
            opened.load()
            if opened.width * opened.height > _MAX_PIXELS:
                raise WallfollowError(f"map image {path} has more than {_MAX_PIXELS} pixels", where)
            if opened.mode in ("I;16", "I;16B", "I;16L", "I"):
                arr = np.asarray(opened, dtype=np.float64)
                top = 65535.0 if opened.mode.startswith("I;16") or arr.max() > 255 else 255.0
                return (arr / top)[..., None], None
            img: Image.Image = opened
            if img.mode == "P":
                img = img.convert("RGBA" if "transparency" in img.info else "RGB")
            elif img.mode not in ("L", "LA", "RGB", "RGBA"):
                img = img.convert("RGB")
            arr = np.asarray(img, dtype=np.float64) / 255.0
    except FileNotFoundError:
        raise WallfollowError(f"map image not found: {path}", where) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise WallfollowError(f"cannot read map image {path}: {exc}", where) from None
    if arr.ndim == 2:
        return arr[..., None], None
    if arr.shape[2] in (2, 4):
        return arr[..., :-1], arr[..., -1]
    return arr, None


def classify_pixels(
    channels: FloatArray, alpha: FloatArray | None, mode: str, negate: bool, occupied: float, free: float
) -> tuple[BoolArray, BoolArray]:
    """(occupied, unknown) masks of an image, as map_server decides them (see the module docstring)."""
    if mode == "raw":
        value = np.rint(channels.mean(axis=2) * 255.0)
        known = value <= 100.0
        occ = np.where(known, value / 100.0, 0.0)
    else:
        parts = (
            channels
            if alpha is None or mode != "trinary"
            else np.concatenate([channels, alpha[..., None]], 2)
        )
        shade = parts.mean(axis=2)
        occ = shade if negate else 1.0 - shade
        known = np.ones(occ.shape, dtype=np.bool_)
        if mode == "scale" and alpha is not None:
            known &= alpha >= 1.0
    is_occupied = known & (occ > occupied)
    is_free = known & (occ < free)
    return is_occupied, ~(is_occupied | is_free)


def load_map_server(path: str | Path) -> MapServerMap:
    """Read a map_server YAML and its image.

    Raises:
        WallfollowError: a missing or bad key, an unreadable image, naming the file.
    """
    path = Path(path)
    settings = _settings(_read_yaml(path), path)
    where = str(path)
    channels, alpha = _channels(settings["image"], where)
    occupied, unknown = classify_pixels(
        channels, alpha, settings["mode"], settings["negate"], settings["occupied"], settings["free"]
    )
    obstacle = occupied if settings["unknown_free"] else occupied | unknown
    x_m, y_m, yaw_rad = settings["origin"]
    res = settings["resolution"]
    notes: list[str] = []
    n_unknown = int(unknown.sum())
    if n_unknown:
        if settings["unknown_free"]:
            notes.append(f"{path.name}: {n_unknown} unknown cells are free (unknown_cells: free)")
        else:
            notes.append(
                f"{path.name}: {n_unknown} unknown cells are obstacles (add 'unknown_cells: free' to the "
                "YAML to make them free)"
            )
    grid = _place(obstacle, res, (x_m, y_m), math.degrees(yaw_rad))
    if yaw_rad != 0.0:
        notes.append(f"{path.name}: the map is turned by its origin's yaw, {math.degrees(yaw_rad):.6g} deg")
    n_occupied = int(occupied.sum())
    return MapServerMap(
        path, grid, n_occupied, int(obstacle.size - n_occupied - n_unknown), n_unknown, tuple(notes)
    )


def _place(obstacle: BoolArray, res: float, origin_m: tuple[float, float], yaw_deg: float) -> OccupancyGrid:
    """Pixels as cells: row 0 of the image is the top, the origin is its lower-left corner."""
    height_px, width_px = obstacle.shape
    if yaw_deg == 0.0:
        return OccupancyGrid(np.ascontiguousarray(obstacle[::-1]), res, origin_m)
    size_m = (width_px * res, height_px * res)
    rad = math.radians(yaw_deg)
    half = (size_m[0] / 2.0, size_m[1] / 2.0)
    centre_rel = (
        math.cos(rad) * half[0] - math.sin(rad) * half[1],
        math.sin(rad) * half[0] + math.cos(rad) * half[1],
    )
    quads = pixel_quads(obstacle, size_m, centre_rel, yaw_deg)  # relative to the origin
    corners = pixel_quads(np.ones((1, 1), dtype=np.bool_), size_m, centre_rel, yaw_deg)[0] / res
    i0, j0 = int(np.floor(corners[:, 0].min() + 1e-9)), int(np.floor(corners[:, 1].min() + 1e-9))
    i1, j1 = int(np.ceil(corners[:, 0].max() - 1e-9)), int(np.ceil(corners[:, 1].max() - 1e-9))
    cells = np.zeros((max(j1 - j0, 1), max(i1 - i0, 1)), dtype=np.bool_)
    if quads.shape[0]:
        ix, iy = convex_cells(quads / res)
        inside = (ix >= i0) & (ix < i0 + cells.shape[1]) & (iy >= j0) & (iy < j0 + cells.shape[0])
        cells[iy[inside] - j0, ix[inside] - i0] = True
    return OccupancyGrid(cells, res, (origin_m[0] + i0 * res, origin_m[1] + j0 * res))
