"""Why a noisy physical episode leaves the grid's path: for every task of `agv transfer` whose two paths differ, the
first step where the observations differ, which values differ (Eq. 2, goal, memory map, visits) and, for each
differing map cell, the scans and beams whose evidence about it differs between the worlds: the grid's exact range,
the physical LiDAR's true and noisy range, the face crossings of the beam near the hit, and what each reading made
of the cell (docs/explanation/generalist.md, "Hits on cell faces").

    python scripts/figures/noise_divergence.py [--policy policies/agv-generalist.pt] [--map mix:10-20] [--tasks 100]
        [--seed 11] [--noise 0.05]

The tasks, seeds and worlds are those of `agv transfer --task random` with `--physics rangefinder_noise=NOISE`.
Only the window observation kinds ("local", "memory") are analysed.
"""

from __future__ import annotations

import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import (
    OneLineParser,
    check_paths,
    load_policy_file,
    non_negative_float,
    positive_int,
    seed_value,
)
from agv_mujoco.envs.mdp import GOAL_DIMS, OBS_DIM, MDPConfig, new_memory, scan_in_cells
from agv_mujoco.maps.scan import AMBIGUOUS_GAP, WINDOW_FREE, WINDOW_OBSTACLE, HitReading, Scan, local_window, read_hits
from agv_mujoco.runs.transfer import make_tasks, run_episode
from agv_mujoco.runs.transfer_trace import first_divergence
from agv_mujoco.worlds.mujoco.lidar import Lidar


@dataclass
class Sensed:
    """One observation's inputs: the AGV's cell, the cell centre (m), the scan and, physically, the noiseless scan
    cast at the same instant."""

    cell: tuple[int, int]
    centre: tuple[float, float]
    scan: Scan
    true_scan: Scan | None


class ScanRecorder:
    """A RunObserver that keeps the scan behind every observation of an episode (reset's, then each step's)."""

    def __init__(self) -> None:
        self.sensed: list[Sensed] = []

    def on_episode_start(self, episode: int, env: Any) -> None:
        self.env, self.sensed = env, []
        self._keep()

    def on_step(self, event: Any) -> None:
        self._keep()

    def _keep(self) -> None:
        world, scan = self.env.world, self.env.world.last_scan
        true_scan = None
        if self.env.world_name == "mujoco":
            true_scan = Lidar(world.model, world.data, None).scan(len(scan.angles), scan.max_range, scan.heading)
        cell = world.cell
        self.sensed.append(Sensed(cell, self.env.layout.centre(cell), scan, true_scan))

    def on_episode_end(self, summary: Any) -> None:
        """Nothing to add."""

    def close(self) -> None:
        """Nothing to release."""


def reading_of(sensed: Sensed, cell_size: float) -> tuple[tuple[float, float], np.ndarray, float, HitReading]:
    origin, ranges, max_range = scan_in_cells(sensed.scan, cell_size, sensed.centre)
    return origin, ranges, max_range, read_hits(origin, sensed.scan.angles, ranges, max_range)


def beam_mark(sensed: Sensed, beam: int, cell: tuple[int, int], cell_size: float, reach: int) -> str:
    """What one beam of a scan made of map cell `cell`: "hit", "free" or "-"."""
    origin, _, _, reading = reading_of(sensed, cell_size)
    one = HitReading(reading.reach[beam : beam + 1], reading.hit[beam : beam + 1])
    footprint = local_window(origin, one, sensed.scan.angles[beam : beam + 1], 2 * reach + 1, None)
    dr, dc = cell[0] - sensed.cell[0], cell[1] - sensed.cell[1]
    if max(abs(dr), abs(dc)) > reach:
        return "-"
    value = footprint[dr + reach, dc + reach]
    return "hit" if value == WINDOW_OBSTACLE else "free" if value == WINDOW_FREE else "-"


def crossings_near(origin: tuple[float, float], angle: float, around: float) -> list[float]:
    """The beam's cell-face crossings within half a cell of `around` (cells)."""
    out = []
    for start, d in ((origin[0], np.cos(angle)), (origin[1], np.sin(angle))):
        if abs(d) > 1e-9:
            for k in range(-12, 13):
                t = (k + 0.5 - start) / d
                if t > 0 and abs(t - around) < 0.5:
                    out.append(round(float(t), 3))
    return sorted(out)


def kind_of(grid_range: float, noisy: float, faces: list[float], max_range: float) -> str:
    """A name for why a beam's evidence differs."""
    if max(grid_range, noisy) >= max_range - AMBIGUOUS_GAP:
        return "near the range limit"
    close = [b - a for a, b in zip(faces, faces[1:], strict=False)]
    if close and min(close) < AMBIGUOUS_GAP:
        return "corner pair"
    return "noise beyond half a face gap"


def explain(
    task: Any,
    grid: list[Sensed],
    mujoco: list[Sensed],
    step: int,
    obs_grid: np.ndarray,
    obs_mujoco: np.ndarray,
    config: MDPConfig,
    kinds: Counter,
) -> list[str]:
    """Lines on the observation difference at `step` (0-based index of the observation) and its beams."""
    k = config.local_size
    half, cs = k // 2, task.layout.cell_size
    reach = new_memory(task.layout.shape, config).margin if config.remembers else half
    lines = []
    for i in np.flatnonzero(obs_grid != obs_mujoco):
        if i < OBS_DIM:
            lines.append(f"    Eq. 2 value {i}: grid {obs_grid[i]:g}, mujoco {obs_mujoco[i]:g}")
            kinds["Eq. 2 (rangefinders)"] += 1
            continue
        if i < OBS_DIM + GOAL_DIMS:
            lines.append(f"    goal feature {i - OBS_DIM} differs")
            kinds["goal features"] += 1
            continue
        channel, flat = divmod(int(i) - OBS_DIM - GOAL_DIMS, k * k)
        dr, dc = flat // k - half, flat % k - half
        cell = (grid[step].cell[0] + dr, grid[step].cell[1] + dc)
        name = "visit" if channel == 1 else "map"
        lines.append(
            f"    {name} cell {cell} (window offset {dr:+d},{dc:+d}): grid {obs_grid[i]:g}, mujoco {obs_mujoco[i]:g}"
        )
        if channel == 1:
            kinds["visit channel"] += 1
            continue
        for s in range(step + 1):
            for beam in range(len(grid[s].scan.angles)):
                g_mark = beam_mark(grid[s], beam, cell, cs, reach)
                m_mark = beam_mark(mujoco[s], beam, cell, cs, reach)
                if g_mark == m_mark:
                    continue
                origin, ranges, max_range, _ = reading_of(mujoco[s], cs)
                _, grid_ranges, _, _ = reading_of(grid[s], cs)
                true_range = float(mujoco[s].true_scan.ranges[beam]) / cs
                angle = float(mujoco[s].scan.angles[beam])
                faces = crossings_near(origin, angle, min(true_range, max_range))
                why = kind_of(float(grid_ranges[beam]), float(ranges[beam]), faces, max_range)
                kinds[why] += 1
                lines.append(
                    f"      scan {s} beam {beam} ({np.degrees(angle):.1f} deg): grid {grid_ranges[beam]:.3f} "
                    f"true {true_range:.3f} noisy {ranges[beam]:.3f} cells, faces near {faces}; "
                    f"grid reads {g_mark}, mujoco {m_mark}: {why}"
                )
    return lines


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/agv-generalist.pt"))
    parser.add_argument("--map", default="mix:10-20")
    parser.add_argument("--tasks", type=positive_int, default=100)
    parser.add_argument("--seed", type=seed_value, default=11)
    parser.add_argument("--noise", type=non_negative_float, default=0.05, help="rangefinder_noise, metres")
    args = parser.parse_args()
    if args.tasks < 1 or args.noise < 0:
        parser.error("--tasks must be >= 1 and --noise >= 0")
    if not args.policy.is_file():
        print(f"noise_divergence.py: --policy {args.policy}: no such file", file=sys.stderr)
        return 2
    check_paths(inputs={"--policy": args.policy})
    policy = load_policy_file(args.policy)
    config = MDPConfig(**policy.mdp)
    if config.observation not in ("local", "memory"):
        print(f"noise_divergence.py: --policy observes {config.observation!r}, not a window kind", file=sys.stderr)
        return 2
    kinds: Counter = Counter()
    divergent = 0
    for task in make_tasks(args.map, args.tasks, args.seed):
        recorders = {"grid": ScanRecorder(), "mujoco": ScanRecorder()}
        physics = {"rangefinder_noise": args.noise}
        traces = {
            w: run_episode(policy, task, w, physics=physics if w == "mujoco" else None, observers=[r])
            for w, r in recorders.items()
        }
        if traces["grid"].path == traces["mujoco"].path:
            continue
        divergent += 1
        d = first_divergence(traces["grid"], traces["mujoco"])
        print(f"task {task.index} ({task.layout.name}): paths part at step {d.step}, cause {d.cause}")
        step = d.step - 1
        obs_grid = np.array(traces["grid"].steps[step].obs)
        obs_mujoco = np.array(traces["mujoco"].steps[step].obs)
        for line in explain(
            task, recorders["grid"].sensed, recorders["mujoco"].sensed, step, obs_grid, obs_mujoco, config, kinds
        ):
            print(line)
    print(
        f"{divergent} of {args.tasks} tasks part ways; differing evidence by kind: "
        + (", ".join(f"{k} {v}" for k, v in kinds.most_common()) or "none")
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
