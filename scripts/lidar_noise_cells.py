"""How often a noisy LiDAR hit marks another cell than the exact hit, with and without snapping it to the nearest
cell face (`agv_mujoco.scan.snap_to_cell_faces`; docs/generalisation.md, "Hits on cell faces").

    python scripts/lidar_noise_cells.py [--noise 0.05] [--maps 30]

Scans from 40 free cells of each of `--maps` random 20x20 maps at 25 % (32 beams, range 8 cells, 1 m cells),
Gaussian noise of `--noise` cells on every hit, as the physical world's `rangefinder_noise` adds it.
"""

from __future__ import annotations

import argparse

import numpy as np

from agv_mujoco.generators import random_layout
from agv_mujoco.scan import HIT_NUDGE, beam_angles, cast_on_grid, snap_to_cell_faces

BEAMS, RANGE = 32, 8.0


def hit_cells(ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (col, row) offsets of the cell each hit point lies in (nudged into the surface, as the window does)."""
    end = ranges + HIT_NUDGE
    return np.floor(end * np.cos(angles) + 0.5).astype(int), -np.floor(end * np.sin(angles) + 0.5).astype(int)


def misplaced(ranges: np.ndarray, truth: tuple[np.ndarray, np.ndarray], angles: np.ndarray, hit: np.ndarray) -> int:
    """How many hits lie in another cell than `truth`'s."""
    cols, rows = hit_cells(ranges, angles)
    return int(((cols != truth[0]) | (rows != truth[1]))[hit].sum())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=float, default=0.05, help="range noise, standard deviation in cells")
    parser.add_argument("--maps", type=int, default=30, help="random maps to scan")
    args = parser.parse_args()
    if args.noise < 0 or args.maps < 1:
        parser.error("--noise must be >= 0 and --maps >= 1")
    rng, angles = np.random.default_rng(0), beam_angles(BEAMS)
    wrong_raw = wrong_snapped = unchanged = hits = 0
    for seed in range(args.maps):
        layout = random_layout(20, 20, 0.25, seed=seed)
        for cell in layout.free_cells()[:40]:
            exact = cast_on_grid(layout.obstacles, cell, BEAMS, RANGE)
            hit = exact < RANGE
            noisy = np.where(hit, np.clip(exact + rng.normal(0.0, args.noise, BEAMS), 0.0, RANGE), RANGE)
            unchanged += int(np.array_equal(snap_to_cell_faces((0.0, 0.0), angles, exact, RANGE), exact))
            truth = hit_cells(exact, angles)
            wrong_raw += misplaced(noisy, truth, angles, hit)
            wrong_snapped += misplaced(snap_to_cell_faces((0.0, 0.0), angles, noisy, RANGE), truth, angles, hit)
            hits += int(hit.sum())
    scans = args.maps * 40
    print(f"{scans} scans, {hits} hits, noise {args.noise} cells")
    print(f"exact scans unchanged by snapping: {unchanged}/{scans}")
    print(f"hits marking another cell: without snapping {wrong_raw / hits:.3f}, "
          f"with snapping {wrong_snapped / hits:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
