"""Nav2 / ROS map-server maps: a ``map.yaml`` that names an image (``map.pgm``) and says how to read its pixels.

Reading follows ``nav2_map_server``'s loader exactly, then turns the occupancy grid into the project's cells:

* **Keys**: ``image`` (a path relative to the YAML's folder, or absolute; any image Pillow opens: PGM, PNG, BMP),
  ``resolution`` (metres per pixel), ``origin`` ``[x, y, yaw]`` (the pose of the lower-left pixel), ``negate``
  (0/1), ``occupied_thresh``, ``free_thresh`` and ``mode`` (``trinary``, the default, ``scale`` or ``raw``).
  ``image`` and ``resolution`` are required; the others default to map_saver's values (origin ``[0, 0, 0]``,
  negate 0, 0.65, 0.25, trinary).
* **Pixel -> occupancy** (-1 unknown, 0 free .. 100 occupied): a pixel's shade is its grey level over the image's
  maximum (colour images are converted to luma first), its occupancy probability ``p = 1 - shade`` (``shade``
  when ``negate``).  Trinary: ``p > occupied_thresh`` -> 100, ``p < free_thresh`` -> 0, else -1.  Scale: the same,
  but a pixel that is not fully opaque is -1 and one between the thresholds is
  ``rint(100 (p - free) / (occupied - free))``.  Raw: the grey level 0..255 itself when it is 0..100, else -1.
* **Row order**: the image's top row is the map's far edge (largest y); an ``OccupancyGrid`` stores the bottom row
  first (cell ``i = x + (H - y - 1) W`` for image row y).  The project's rows run top first, like the image's.
* **Occupancy -> cells**: a pixel *blocks* when it is occupied (100, Nav2 costmaps' default lethal value) or
  unknown (-1): an AGV is never planned through space the map does not know to be free.  With the map's own
  resolution each pixel is one cell.  With a coarser cell (``--cell-size`` or ``MAP@METRES``), which must be a whole
  number k of pixels, each cell covers k x k pixels counted from the lower-left corner (the map origin), and a cell
  is an obstacle when **any** of its pixels blocks; pixels a partial cell at the top or right edge lacks count as
  unknown.  So a coarse cell is free only where the whole square is known to be free.
* **Task**: a Nav2 map has no start or goal; the layout gets `default_task`'s pair, the first and the last free
  cell of its largest free region (train and evaluate it with ``--task random`` or a task file).  The origin is
  read and checked but not kept: the project's ``map`` frame has the map's lower-left corner at (0, 0).

Writing (``agv map export --format nav2``, and the MCAP ``/map`` of the ROS 2 profile, which uses the same
`occupancy_values`) gives one pixel per cell: obstacles 0 (black, occupancy 100), free cells 254 (map_saver's
white), ``mode: trinary``, ``resolution`` = the cell size, ``origin [0, 0, 0]``; the image is written beside the
YAML as ``NAME.pgm`` (8-bit binary PGM).  Both files are written to a temporary name and renamed, the image first,
so a YAML never names a half-written image.  Reading it back gives the same cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agv_mujoco.core.atomic import atomic_write, atomic_write_text
from agv_mujoco.maps.formats import MapFormat, default_task, register_format
from agv_mujoco.maps.layout import MAX_SIDE, Layout, LayoutError

OCCUPIED = 100
FREE = 0
UNKNOWN = -1
MODES = ("trinary", "scale", "raw")
DEFAULTS = {"origin": [0.0, 0.0, 0.0], "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.25, "mode": "trinary"}
"""What a missing key means (map_saver writes these thresholds)."""
FREE_PIXEL = 254
"""The grey level map_saver writes for a free pixel (occupancy probability 1/255: free under any free_thresh)."""
OCCUPIED_PIXEL = 0


@dataclass(frozen=True)
class Nav2Map:
    """A map as the Nav2 map server serves it: occupancy per pixel, image rows top first (`OccupancyGrid` order is
    `grid_data`), metres per pixel and the lower-left pixel's pose."""

    occupancy: np.ndarray
    resolution: float
    origin: tuple[float, float, float]

    def grid_data(self) -> np.ndarray:
        """The occupancy as an `OccupancyGrid`'s flat data: bottom row first."""
        return np.flipud(self.occupancy).ravel()


def occupancy(shade: np.ndarray, mode: str = "trinary", negate: bool = False, occupied_thresh: float = 0.65,
              free_thresh: float = 0.25, opaque: np.ndarray | None = None,
              grey: np.ndarray | None = None) -> np.ndarray:
    """Per-pixel occupancy (int8, -1 / 0..100) from shades in [0, 1], as ``nav2_map_server`` computes it (module doc).

    `opaque` (bool per pixel) matters only in scale mode; `grey` is the 0..255 grey level raw mode reads (default
    ``round(255 shade)``)."""
    shade = np.asarray(shade, dtype=float)
    if mode == "raw":
        level = np.rint(255 * shade) if grey is None else np.asarray(grey, dtype=float)
        return np.where((level >= FREE) & (level <= OCCUPIED), level, UNKNOWN).astype(np.int8)
    p = shade if negate else 1.0 - shade
    out = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if mode == "scale":
        between = np.rint((p - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
        out = np.clip(between, FREE, OCCUPIED).astype(np.int8)
    elif mode != "trinary":
        raise LayoutError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    out[p > occupied_thresh] = OCCUPIED
    out[p < free_thresh] = FREE
    if mode == "scale" and opaque is not None:
        out[~np.asarray(opaque, dtype=bool)] = UNKNOWN
    return out


def blocking(occupancy_grid: np.ndarray) -> np.ndarray:
    """Pixels an AGV may not enter: occupied (100) or unknown (-1)."""
    grid = np.asarray(occupancy_grid)
    return (grid >= OCCUPIED) | (grid == UNKNOWN)


def obstacle_cells(occupancy_grid: np.ndarray, pixels_per_cell: int = 1) -> np.ndarray:
    """The cells (rows top first) of an occupancy image, `pixels_per_cell` pixels a side, blocked when any pixel in
    them blocks; cells are counted from the lower-left pixel, and a partial cell at the top or right edge has its
    missing pixels taken as unknown (module doc)."""
    blocked = blocking(occupancy_grid)
    k = int(pixels_per_cell)
    if k == 1:
        return blocked
    height, width = blocked.shape
    rows, cols = -(-height // k), -(-width // k)
    padded = np.ones((rows * k, cols * k), dtype=bool)  # the top and right margins: unknown
    padded[rows * k - height:, :width] = blocked  # the image's bottom row on the padded grid's bottom row
    return padded.reshape(rows, k, cols, k).any(axis=(1, 3))


def occupancy_values(obstacles: np.ndarray) -> np.ndarray:
    """The project's cells as occupancy (int8, rows top first): 100 obstacle, 0 free.  Export and the ROS 2 log's
    ``/map`` both use this, so a map read back from either has the same cells."""
    return np.where(np.asarray(obstacles, dtype=bool), OCCUPIED, FREE).astype(np.int8)


# -- files -------------------------------------------------------------------------------------------------------
def _load_yaml(path: Path) -> dict[str, Any]:
    import yaml

    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LayoutError(f"no such map file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LayoutError(f"cannot read the file: {exc}") from None
    except yaml.YAMLError as exc:
        raise LayoutError(f"not YAML: {exc}") from None
    if not isinstance(document, dict):
        raise LayoutError("a Nav2 map.yaml is a mapping with image, resolution, origin, ...")
    return document


def _number(path: Path, document: dict[str, Any], key: str, low: float, high: float) -> float:
    value = document.get(key, DEFAULTS.get(key))
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise LayoutError(f"{key} must be a number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def _image_shades(image_path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(shade in [0, 1], opaque, grey level 0..255) per pixel of the map image."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(image_path) as image:
            image.load()
            alpha = np.asarray(image.getchannel("A")) if "A" in image.getbands() else None
            if image.mode in ("I;16", "I;16B", "I;16L", "I"):
                raw = np.asarray(image, dtype=float)
                maximum = 65535.0 if image.mode.startswith("I;16") or raw.max() > 255 else 255.0
                grey = np.rint(raw / maximum * 255)
                shade = raw / maximum
            else:
                grey = np.asarray(image.convert("L"), dtype=float)
                shade = grey / 255.0
    except FileNotFoundError:
        raise LayoutError(f"image {image_path} does not exist") from None
    except (UnidentifiedImageError, OSError, ValueError) as exc:  # ValueError: Pillow's "not enough image data"
        raise LayoutError(f"cannot read image {image_path}: {exc}") from None
    opaque = np.ones(shade.shape, dtype=bool) if alpha is None else alpha == 255
    return shade, opaque, grey


def read_nav2(path: str | Path) -> Nav2Map:
    """The occupancy grid a ``map.yaml`` describes, as the Nav2 map server would serve it."""
    path = Path(path)
    document = _load_yaml(path)
    image = document.get("image")
    if not isinstance(image, str) or not image:
        raise LayoutError("'image' must name the map image (e.g. image: map.pgm)")
    if "resolution" not in document:
        raise LayoutError("'resolution' (metres per pixel) is missing")
    resolution = _number(path, document, "resolution", 0.0, math.inf)
    if resolution <= 0:
        raise LayoutError(f"resolution must be positive, got {resolution:g}")
    origin = document.get("origin", DEFAULTS["origin"])
    if (not isinstance(origin, list) or len(origin) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)):
        raise LayoutError(f"origin must be [x, y, yaw], got {origin!r}")
    negate = document.get("negate", DEFAULTS["negate"])
    if negate not in (0, 1):  # True and False compare equal to 1 and 0
        raise LayoutError(f"negate must be 0 or 1, got {negate!r}")
    occupied_thresh = _number(path, document, "occupied_thresh", 0.0, 1.0)
    free_thresh = _number(path, document, "free_thresh", 0.0, 1.0)
    if free_thresh >= occupied_thresh:
        raise LayoutError(f"free_thresh {free_thresh:g} must be below occupied_thresh {occupied_thresh:g}")
    mode = document.get("mode", DEFAULTS["mode"])
    if mode not in MODES:
        raise LayoutError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    shade, opaque, grey = _image_shades(image_path)
    grid = occupancy(shade, mode, bool(negate), occupied_thresh, free_thresh, opaque, grey)
    return Nav2Map(grid, resolution, (float(origin[0]), float(origin[1]), float(origin[2])))


def pixels_per_cell(resolution: float, cell_size: float, path: Path | str = "") -> int:
    """How many pixels make one cell's side; a LayoutError unless `cell_size` is a whole multiple of `resolution`."""
    ratio = cell_size / resolution
    k = round(ratio)
    if k < 1 or abs(ratio - k) > 1e-6 * max(1.0, ratio):
        raise LayoutError(f"cell size {cell_size:g} m is not a whole number of {resolution:g} m pixels "
                          f"(try {max(k, 1) * resolution:g})")
    return k


def read_layout(path: Path, cell_size: float | None = None) -> Layout:
    """A Nav2 map as a layout: cells of `cell_size` metres (default: the resolution), the default task."""
    nav2 = read_nav2(path)
    size = nav2.resolution if cell_size is None else cell_size
    k = pixels_per_cell(nav2.resolution, size, path)
    height, width = nav2.occupancy.shape
    side = max(-(-height // k), -(-width // k))
    if side > MAX_SIDE:
        smallest = -(-max(height, width) // MAX_SIDE) * nav2.resolution
        raise LayoutError(f"{height}x{width} pixels at {size:g} m per cell is {side} cells a side, over "
                          f"the {MAX_SIDE} the project supports; use a coarser cell, e.g. --cell-size {smallest:g}")
    obstacles = obstacle_cells(nav2.occupancy, k)
    start, goal = default_task(obstacles)
    return Layout(obstacles, start, goal, size, name=path.stem)


def write_nav2(obstacles: np.ndarray, cell_size: float, path: str | Path) -> Path:
    """Write cells (rows top first) as ``path`` (the YAML) and ``path`` with suffix .pgm (the image, one pixel per
    cell); returns the image's path."""
    from PIL import Image

    path = Path(path)
    image_path = path.with_suffix(".pgm")
    pixels = np.where(occupancy_values(obstacles) == OCCUPIED, OCCUPIED_PIXEL, FREE_PIXEL).astype(np.uint8)
    with atomic_write(image_path, "wb") as fh:
        Image.fromarray(pixels, mode="L").save(fh, format="PPM")  # mode L -> binary PGM (P5)
    atomic_write_text(path, (
        f"image: {image_path.name}\n"
        "mode: trinary\n"
        f"resolution: {cell_size!r}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {DEFAULTS['occupied_thresh']}\n"
        f"free_thresh: {DEFAULTS['free_thresh']}\n"))
    return image_path


NAV2 = register_format(MapFormat("nav2", (".yaml", ".yml"), read=read_layout,
                                 write=lambda layout, path: write_nav2(layout.obstacles, layout.cell_size, path)))
