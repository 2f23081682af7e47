"""Are two sweeps' learning figures the same within seed noise?  Compares two `tables.md` files written by
`agv sweep` (e.g. the NumPy learner's, kept in git history, against the torch learner's).

Every table cell of the form ``mean ± std`` (mean and sample std over the sweep's seeds) is paired with the cell of
the same table, row and column in the other file, and the difference of the means is set against the seed noise of
both: z = (new - old) / sqrt(std_old^2 / n_old + std_new^2 / n_new), Welch's statistic.  With ~90 figures in a
sweep a few |z| > 2 come by chance (about 1 in 20 under the null); |z| > 3 is what this script calls "outside seed
noise".  Cells whose both stds are 0 (e.g. a greedy policy that never reaches the goal: 300.00 ± 0.00) compare
exactly.  Prints one line per cell and a summary.

    python scripts/figures/compare_sweep_tables.py OLD_tables.md NEW_tables.md --seeds 5
    git show 23b9d59:docs/results/tables.md > /tmp/old.md
    python scripts/figures/compare_sweep_tables.py /tmp/old.md docs/results/tables.md
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, check_paths, positive_int

CELL = re.compile(r"^(-?\d+(?:\.\d+)?) ± (\d+(?:\.\d+)?)")
OUTSIDE = 3.0
"""|z| beyond which a difference is called outside seed noise."""


def cells(text: str) -> dict[tuple[str, str, str], tuple[float, float]]:
    """``(section, row label, column header) -> (mean, std)`` for every ``mean ± std`` cell of a tables.md."""
    found: dict[tuple[str, str, str], tuple[float, float]] = {}
    section, header = "", []
    for line in text.splitlines():
        if line.startswith("## "):
            section, header = line[3:].strip(), []
            continue
        if not line.startswith("|") or set(line) <= set("|-"):
            continue
        row = [c.strip() for c in line.strip("|").split("|")]
        if not header:  # a repeated header ("ratio" after each "...: success") is named after the one before it
            header = [h if row.count(h) == 1 else f"{row[i - 1]} / {h}" for i, h in enumerate(row)]
            continue
        label = " / ".join(c for c, h in zip(row, header, strict=False) if h in ("algorithm", "statistic"))
        for value, column in zip(row, header, strict=False):
            if match := CELL.match(value):
                found[(section, label, column)] = (float(match[1]), float(match[2]))
    return found


def welch_z(old: tuple[float, float], new: tuple[float, float], n_old: int, n_new: int) -> float:
    noise = math.sqrt(old[1] ** 2 / n_old + new[1] ** 2 / n_new)
    if noise == 0:
        return 0.0 if old[0] == new[0] else math.inf
    return (new[0] - old[0]) / noise


def main() -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path, help="the first sweep's tables.md")
    parser.add_argument("new", type=Path, help="the second sweep's tables.md")
    parser.add_argument("--seeds", type=positive_int, default=5, help="seeds per figure in both sweeps (default 5)")
    args = parser.parse_args()
    check_paths(inputs={"OLD": args.old, "NEW": args.new})
    if args.seeds < 2:
        raise CLIError("--seeds must be at least 2 (a sample std needs two seeds)")
    old, new = cells(args.old.read_text()), cells(args.new.read_text())
    shared = [key for key in old if key in new]
    if not shared:
        print("compare_sweep_tables: the two files share no mean ± std cell", file=sys.stderr)
        return 2
    outside, beyond_two = [], 0
    print(f"{'table':<58}{'row':<44}{'column':<36}{'old':>16}{'new':>16}{'z':>7}")
    for key in shared:
        z = welch_z(old[key], new[key], args.seeds, args.seeds)
        beyond_two += abs(z) > 2
        if abs(z) > OUTSIDE:
            outside.append(key)
        section, label, column = key
        print(f"{section[:57]:<58}{label[:43]:<44}{column[:35]:<36}{old[key][0]:>9.2f} ± {old[key][1]:<4.2f}"
              f"{new[key][0]:>9.2f} ± {new[key][1]:<4.2f}{z:>7.1f}")
    print(f"{len(shared)} figures compared; |z| > 2: {beyond_two} (about {len(shared) / 20:.0f} expected by chance); "
          f"|z| > {OUTSIDE:.0f} (outside seed noise): {len(outside)}")
    for section, label, column in outside:
        print(f"  outside: {section} / {label} / {column}")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
