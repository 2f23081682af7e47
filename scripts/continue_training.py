"""Continue a trained run on another map source or task mode: a curriculum stage for `agv train`.

    python scripts/continue_training.py --from runs/generalist --out runs/generalist-traps \\
        --map mix:10-30:traps --task fixed --episodes 4000

`agv train --resume` continues a run on the map it was started on; a curriculum changes what the learner sees
part-way.  This copies the run folder `--from` (its state.pt keeps the weights, Adam's moments, the replay buffer,
epsilon and every random stream) to `--out`, points the copy's saved configuration at the new `--map` / `--task`,
and resumes it to `--episodes` in total, so the new stage starts from exactly where the first one stopped (its
replay buffer still holds the first stage's last transitions) and the source run is left as it was.  The policy is
`--out`/policy.pt; metrics.csv continues the source's episode numbering.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, load_map, positive_int
from agv_mujoco.core.atomic import atomic_write_json
from agv_mujoco.runs.training import TrainConfig, holds_run, train


def continue_run(source: Path, out: Path, map_spec: str, task: str, episodes: int) -> Path:
    """Copy the run `source` to `out`, switch its map and task, train it on to `episodes`; the policy's path."""
    shutil.copytree(source, out, dirs_exist_ok=True)
    config = json.loads((out / "config.json").read_text())
    config["train"].update(map=map_spec, task=task, out=str(out))
    atomic_write_json(out / "config.json", config, indent=2)
    return train(TrainConfig(**config["train"] | {"episodes": episodes}), resume=True).policy_path


def problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the arguments, checked before anything is copied (None: nothing)."""
    state = args.source / "state.pt"
    if not state.is_file() or not (args.source / "config.json").is_file():
        return f"--from: {args.source} holds no run to continue (state.pt and config.json are needed)"
    if args.out.resolve() == args.source.resolve():
        return "--out: must differ from --from (the source run is kept as it is)"
    if holds_run(args.out):
        return f"--out: {args.out} already holds a run"
    done = json.loads((args.source / "config.json").read_text())["train"]["episodes"]
    if args.episodes <= done:
        return f"--episodes: {args.episodes} is not more than the {done} episodes {args.source} has trained"
    try:
        load_map(args.map)
    except CLIError as exc:
        return str(exc)
    return None


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--from", dest="source", type=Path, required=True, help="the run folder to continue")
    parser.add_argument("--out", type=Path, required=True, help="the new run folder")
    parser.add_argument("--map", required=True, help="the map source of the new stage (e.g. mix:10-30:traps)")
    parser.add_argument("--task", choices=("fixed", "random"), required=True, help="task mode of the new stage")
    parser.add_argument("--episodes", type=positive_int, required=True, help="episodes in total, both stages together")
    args = parser.parse_args()
    if (why := problem(args)) is not None:
        print(f"continue_training: {why}", file=sys.stderr)
        return 2
    print(continue_run(args.source, args.out, args.map, args.task, args.episodes))
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
