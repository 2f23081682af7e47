"""`agv fleet train-guidance`: a guidance graph for PIBT, learned with the project's DQN core on generated warehouses.

Each free cell of a warehouse picks a horizontal and a vertical preferred direction (or none) from what it sees:
the parity of its row or column and which cells one and two steps away are free.  A move against a preference
costs 3, and PIBT ranks its candidates by their cost to the goal over that graph
(`agv_mujoco.fleet.guidance_training`).  It trains on generated warehouses only, never on a benchmark map.  The
saved file is a policy: ``agv fleet --policy FILE`` and ``agv bench fleet --policy FILE`` run PIBT guided by it.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from agv_mujoco.cli.common import (
    add_seed_argument,
    check_paths,
    examples,
    non_negative_int,
    positive_int,
    user_errors,
)


def register(fleet: argparse._SubParsersAction) -> None:
    parser = fleet.add_parser(
        "train-guidance", help="train a guidance graph for PIBT: every cell's preferred directions, learned",
        description=__doc__.split("\n\n", 1)[1].strip(),
        epilog=examples("agv fleet train-guidance --runs 600 --seed 0 --out runs/guidance.pt",
                        "agv bench fleet --suite pogema-warehouse --planner pibt --policy runs/guidance.pt "
                        "--agents 128,160,192 --seeds 8"))
    parser.add_argument("--runs", type=non_negative_int,
                        help="guided fleet runs, each one decision of every cell (default: 600; 0 saves the "
                             "untrained network)")
    parser.add_argument("--draws-per-map", type=positive_int, metavar="N",
                        help="guidance draws run against each generated map's plain-PIBT throughput (default: 4)")
    parser.add_argument("--steps", type=positive_int, help="fleet steps per run (default: 200)")
    parser.add_argument("--validate-every", type=positive_int, metavar="RUNS",
                        help="runs between greedy checks on the validation warehouses, whose best weights are kept "
                             "(default: 50)")
    add_seed_argument(parser, "the learner and every drawn map")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.pt", help="the policy file to write")
    parser.set_defaults(func=run, command="fleet train-guidance")


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.fleet.guidance_training import GuidanceTraining, save_guidance, train_guidance

    check_paths(outputs={"--out": args.out})
    given = {"runs": args.runs, "draws_per_map": args.draws_per_map, "steps": args.steps,
             "validate_every": args.validate_every}
    settings = GuidanceTraining(**{key: value for key, value in given.items() if value is not None})
    learner, summary = train_guidance(settings, seed=args.seed, progress=lambda line: print(line, flush=True))
    summary["command"] = "agv fleet train-guidance " + shlex.join([
        "--runs", str(settings.runs), "--draws-per-map", str(settings.draws_per_map), "--steps",
        str(settings.steps), "--validate-every", str(settings.validate_every), "--seed", str(args.seed),
        "--out", str(args.out)])
    save_guidance(args.out, learner, summary)
    print(f"wrote {args.out} after {summary['seconds']:.0f} s")
    return 0
