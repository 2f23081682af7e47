"""`agv fleet train`: the fleet policy, one Q-network shared by every AGV (`agv_mujoco.fleet.training`).

One `bper` learner member whose envs are the AGVs, acting on the fleet observation (`agv_mujoco.fleet.observation`:
the Eq. 2 state, the heuristic channels of the map's shortest-path distance field, and the neighbours' wanted moves
and precedence).  The saved file is an ordinary policy: ``agv fleet --policy FILE`` runs it on every AGV.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from agv_mujoco.cli.common import (
    add_seed_argument,
    check_paths,
    examples,
    load_map,
    map_file,
    positive_int,
    unit_float,
    user_errors,
)


def stages(text: str) -> list[tuple[int, int]]:
    """argparse type: the curriculum ``4:2000,8:12000`` -> [(4, 2000), (8, 12000)], AGVs and fleet steps >= 1;
    ``drawn`` for the AGVs (``8:2000,drawn:12000``) trains that stage across generated maps and densities
    (`agv_mujoco.fleet.training.DRAWN`)."""
    from agv_mujoco.fleet.training import DRAWN

    try:
        parsed = [(DRAWN if agvs.strip() == "drawn" else int(agvs), int(steps))
                  for agvs, _, steps in (part.partition(":") for part in text.split(","))]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AGVS:STEPS,... e.g. 4:2000,8:12000 or 8:2000,drawn:12000, got "
                                         f"{text!r}") from None
    if not parsed or any(p[1] < 1 or (p[0] < 1 and p[0] != DRAWN) for p in parsed):
        raise argparse.ArgumentTypeError(f"expected AGVS:STEPS,... with positive numbers (or drawn AGVs), got "
                                         f"{text!r}")
    return parsed


def discount(text: str) -> float:
    """argparse type: a discount factor, at least 0 and below 1."""
    value = unit_float(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must be below 1, got {text}")
    return value


def register(fleet: argparse._SubParsersAction) -> None:
    parser = fleet.add_parser(
        "train", help="train the fleet policy: one Q-network shared by every AGV, the other AGVs in view",
        description=__doc__.split("\n\n", 1)[1].strip(),
        epilog=examples("agv fleet train --stages 4:2000,8:12000 --seed 0 --out runs/fleet-8.pt",
                        "agv fleet train --stages 8:2000,drawn:12000 --seed 0 --out runs/fleet-drawn.pt",
                        "agv fleet --agvs 8 --policy runs/fleet-8.pt --steps 1000"))
    parser.add_argument("--map", default="warehouse-20x30", help="map spec the fleet trains on (a generator spec "
                        "draws one layout with --seed)")
    parser.add_argument("--stages", type=stages, default="4:2000,8:12000", metavar="AGVS:STEPS,...",
                        help="the curriculum: so many AGVs for so many fleet steps, stage after stage; 'drawn' "
                             "AGVs: a generated warehouse, AGV count (6-15 %% of its free cells) and task kind drawn "
                             "at every restart, across maps and densities (validated on generated maps too)")
    parser.add_argument("--segment", type=positive_int, default=100, metavar="STEPS",
                        help="fleet steps per exploration-schedule update (the lifelong run's 'episode')")
    parser.add_argument("--shield", action="store_true",
                        help="train under the collision shield (CS-PIBT) the policy then runs under (agv fleet "
                             "--execution shield): PIBT executes the network's preferences, the executed move is "
                             "learned from")
    parser.add_argument("--lanes", action="store_true",
                        help="the fleet-heuristic-lanes observation: the parity of the AGV's row and column and "
                             "which cells one and two steps away are free, so a network could learn lane "
                             "conventions")
    parser.add_argument("--one-way", action="store_true",
                        help="the fleet-heuristic-one-way observation: the lanes one and each move's drop of the "
                             "least cost to the goal over one-way-pibt's one-way streets, which the progress reward "
                             "counts too (the policy learns for that guidance graph)")
    parser.add_argument("--gamma", type=discount, metavar="G",
                        help="the learner's discount (default 0.8: the decisions are local)")
    add_seed_argument(parser, "the learner, the starts and every task stream")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.pt", help="the policy file to write")
    parser.add_argument("--history", type=Path, metavar="FILE.json", help="write the per-segment training curve here")
    parser.set_defaults(func=run, command="fleet train")


@user_errors
def run(args: argparse.Namespace) -> int:
    import numpy as np

    from agv_mujoco.core.atomic import atomic_write_json
    from agv_mujoco.fleet.training import DRAWN, fleet_learner_config, save_fleet_policy, train_fleet_policy

    check_paths(inputs={"--map": map_file(args.map)}, outputs={"--out": args.out, "--history": args.history})
    layout = load_map(args.map).sample(np.random.default_rng(args.seed))
    learner, summary = train_fleet_policy(layout, args.stages, seed=args.seed, segment=args.segment,
                                          shield=args.shield, lanes=args.lanes, one_way=args.one_way,
                                          config=None if args.gamma is None else fleet_learner_config(gamma=args.gamma),
                                          progress=lambda line: print(line, flush=True))
    summary["map"] = args.map
    curriculum = ",".join(f"{'drawn' if agvs == DRAWN else agvs}:{steps}" for agvs, steps in args.stages)
    summary["command"] = "agv fleet train " + shlex.join([
        "--map", args.map, "--stages", curriculum, "--segment", str(args.segment), "--seed", str(args.seed),
        "--out", str(args.out)] + (["--shield"] if args.shield else []) + (["--lanes"] if args.lanes else [])
        + (["--one-way"] if args.one_way else [])
        + ([] if args.gamma is None else ["--gamma", str(args.gamma)]))
    save_fleet_policy(args.out, learner, summary)
    if args.history is not None:
        atomic_write_json(args.history, summary["history"], indent=1)
    print(f"wrote {args.out} after {summary['seconds']:.0f} s")
    return 0
