"""Re-evaluate every shipped policy on the rows of its card (policies/*.md) and compare with the printed figures.

Each card names its base `agv eval` command and one row per set of flags; this runs each row through the same
library call `agv eval` makes and prints the card's success rate and mean path length beside the new ones.

    python scripts/figures/check_policy_cards.py            # all cards
    python scripts/figures/check_policy_cards.py policies/bper-paper10.md
"""

from __future__ import annotations

import re
import shlex
import sys
from pathlib import Path

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths
from agv_mujoco.runs.evaluation import evaluate


def rows(card: Path) -> list[tuple[list[str], float, float]]:
    """(eval argv, card success, card mean path length) per table row of the card."""
    text = card.read_text()
    found = re.search(r"`agv eval ([^`]+)`", text)
    if found is None:  # a fleet policy's card: its figures come from `agv fleet` (docs/results/fleet.md), not eval
        return []
    base = found.group(1)
    out = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or not cells[0].startswith("`"):
            continue
        if cells[1].startswith("`--"):  # map | flags | success | mean / std | ...
            flags, success, lengths = f"--map {cells[0].strip('`')} {cells[1].split('`')[1]}", cells[2], cells[3]
            mean = lengths.split("/")[0]
        elif cells[0].startswith("`--"):  # flags | success | median / mean / ... | ...
            flags, success, lengths = cells[0].split("`")[1], cells[1], cells[2]
            mean = lengths.split("/")[1]
        else:
            continue
        argv = shlex.split(base.replace("--map M", "")) + shlex.split(flags)
        out.append((argv, float(success.strip("*")), float(mean)))
    return out


def run_row(argv: list[str]) -> tuple[float, float]:
    opts = {"--mode": "greedy", "--task": "fixed", "--tau": None, "--loop-memory": False}
    it = iter(argv)
    for token in it:
        opts[token] = True if token == "--loop-memory" else next(it)
    policy = load_policy(opts["--policy"])
    result = evaluate(policy, opts["--map"], tasks=int(opts["--tasks"]), seed=int(opts["--seed"]),
                      mode=opts["--mode"], task=opts["--task"],
                      tau=None if opts["--tau"] is None else float(opts["--tau"]), loop_memory=opts["--loop-memory"])
    return result["success_rate"], result["path_length"]["mean"]


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("cards", nargs="*", type=Path, default=sorted(Path("policies").glob("*.md")))
    args = parser.parse_args()
    check_paths(inputs={f"CARD {i}": card for i, card in enumerate(args.cards)})
    mismatches = 0
    print(f"{'card':<26}{'flags':<58}{'success card/now':>18}{'mean path card/now':>22}")
    for card in args.cards:
        for argv, success, mean in rows(card):
            now_success, now_mean = run_row(argv)
            same = round(now_success, 3) == success and abs(now_mean - mean) < 0.0051
            mismatches += not same
            flags = " ".join(a for a in argv if not a.startswith("policies/"))
            print(f"{card.stem:<26}{flags:<58}{success:>9.3f}/{now_success:<8.3f}{mean:>11.2f}/{now_mean:<9.2f}"
                  f"{'' if same else '  DIFFERS'}", flush=True)
    print(f"{mismatches} row(s) differ")
    sys.exit(1 if mismatches else 0)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
