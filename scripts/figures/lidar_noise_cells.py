"""How often range noise changes what a LiDAR scan tells about the cells, with and without `scan.read_hits`
(docs/explanation/generalist.md, "Hits on cell faces"), and what the reading costs in obstacle cells left unmarked.

    python scripts/figures/lidar_noise_cells.py [--noise 0.05] [--maps 30]

Scans from 40 free cells of each of `--maps` random 20x20 maps at 25 % (32 beams, range 8 cells, 1 m cells),
Gaussian noise of `--noise` cells on every hit, as the physical world's `rangefinder_noise` adds it (a hit pushed
past the range reads as a miss).  For each scan it builds the 17x17 footprint the memory observation records
(`scan.local_window`) from the noisy ranges taken as they are and from `read_hits`, and compares each with the
same construction on the exact ranges.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, non_negative_float, positive_int
from agv_mujoco.maps.generators import random_layout
from agv_mujoco.maps.scan import WINDOW_OBSTACLE, HitReading, beam_angles, cast_on_grid, local_window, read_hits

BEAMS, RANGE, FOOTPRINT = 32, 8.0, 17
ORIGIN = (0.0, 0.0)


def as_measured(ranges: np.ndarray) -> HitReading:
    """The evidence of ranges taken as they are: free up to the range, a hit where it ends inside the range."""
    return HitReading(ranges, ranges < RANGE)


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", type=non_negative_float, default=0.05,
                        help="range noise, standard deviation in cells")
    parser.add_argument("--maps", type=positive_int, default=30, help="random maps to scan")
    args = parser.parse_args()
    if args.noise < 0 or args.maps < 1:
        parser.error("--noise must be >= 0 and --maps >= 1")
    rng, angles = np.random.default_rng(0), beam_angles(BEAMS)
    differ_raw = differ_read = cells_raw = cells_read = scans = 0
    obstacles_exact = obstacles_read = 0
    for seed in range(args.maps):
        layout = random_layout(20, 20, 0.25, seed=seed)
        for cell in layout.free_cells()[:40]:
            exact = cast_on_grid(layout.obstacles, cell, BEAMS, RANGE)
            hit = exact < RANGE
            noisy = np.where(hit, np.clip(exact + rng.normal(0.0, args.noise, BEAMS), 0.0, RANGE), RANGE)
            truth_raw = local_window(ORIGIN, as_measured(exact), angles, FOOTPRINT, None)
            truth_read = local_window(ORIGIN, read_hits(ORIGIN, angles, exact, RANGE), angles, FOOTPRINT, None)
            seen_raw = local_window(ORIGIN, as_measured(noisy), angles, FOOTPRINT, None)
            seen_read = local_window(ORIGIN, read_hits(ORIGIN, angles, noisy, RANGE), angles, FOOTPRINT, None)
            differ_raw += int(not np.array_equal(seen_raw, truth_raw))
            differ_read += int(not np.array_equal(seen_read, truth_read))
            cells_raw += int((seen_raw != truth_raw).sum())
            cells_read += int((seen_read != truth_read).sum())
            obstacles_exact += int((truth_raw == WINDOW_OBSTACLE).sum())
            obstacles_read += int((truth_read == WINDOW_OBSTACLE).sum())
            scans += 1
    print(f"{scans} scans of {FOOTPRINT}x{FOOTPRINT} cells, noise {args.noise} cells")
    print(
        f"scans whose cells differ from the exact scan's: ranges as measured {differ_raw / scans:.3f}, "
        f"read_hits {differ_read / scans:.4f}"
    )
    print(f"cells that differ per scan: ranges as measured {cells_raw / scans:.3f}, read_hits {cells_read / scans:.4f}")
    print(
        f"obstacle cells an exact scan marks: as measured {obstacles_exact / scans:.2f}, "
        f"read_hits {obstacles_read / scans:.2f} per scan ({obstacles_read / obstacles_exact:.3f})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
