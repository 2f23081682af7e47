"""Train the fleet policy (issue 15): parameter sharing on the project's DQN core, other AGVs in view.

    python scripts/train_fleet_policy.py [--stages 4:2000,8:12000] [--seed 0] [--out policies/fleet-heuristic-8.pt]

One `bper` learner member whose envs are the AGVs (`agv_mujoco.fleet.training`), acting on the fleet observation
(`agv_mujoco.fleet.observation`: the Eq. 2 state, the heuristic channels of the map's shortest-path distance field,
and the neighbours' wanted moves and precedence).  `--stages` is the curriculum, AGVs:fleet-steps in order.  The
saved file is an ordinary policy: ``agv fleet --policy FILE`` runs it on every AGV.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int, seed_value
from agv_mujoco.fleet.training import save_fleet_policy, train_fleet_policy
from agv_mujoco.maps.specs import load_named


def stages(text: str) -> list[tuple[int, int]]:
    """``4:2000,8:6000`` -> [(4, 2000), (8, 6000)]."""
    try:
        parsed = [tuple(int(v) for v in part.split(":")) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AGVS:STEPS,... got {text!r}") from None
    if not parsed or any(len(p) != 2 or p[0] < 1 or p[1] < 1 for p in parsed):
        raise argparse.ArgumentTypeError(f"expected AGVS:STEPS,... with positive numbers, got {text!r}")
    return parsed


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse-20x30")
    parser.add_argument("--stages", type=stages, default=stages("4:2000,8:12000"),
                        help="curriculum: AGVS:FLEET_STEPS,... trained in order")
    parser.add_argument("--segment", type=positive_int, default=100, help="fleet steps per exploration-schedule update")
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--out", type=Path, default=Path("policies/fleet-heuristic-8.pt"))
    parser.add_argument("--history", type=Path, help="write the per-segment training curve here (JSON)")
    args = parser.parse_args()
    learner, summary = train_fleet_policy(load_named(args.map), args.stages, seed=args.seed, segment=args.segment,
                                          progress=lambda line: print(line, flush=True))
    summary["map"] = args.map
    summary["command"] = "python scripts/train_fleet_policy.py " + " ".join(
        f"--{k} {v}" for k, v in (("stages", ",".join(f"{a}:{s}" for a, s in args.stages)), ("seed", args.seed),
                                   ("segment", args.segment), ("out", args.out)))
    save_fleet_policy(args.out, learner, summary)
    if args.history is not None:
        args.history.write_text(json.dumps(summary["history"], indent=1) + "\n")
    print(f"wrote {args.out} after {summary['seconds']:.0f} s")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
