"""scripts/figures/compare_sweep_tables.py: the figures of two sweeps set against their seed noise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts" / "figures"))
import compare_sweep_tables  # noqa: E402

TABLE = """## Table 4: completion rate, paper-10

| algorithm | 50: paper | 50: ours | 500: ours |
|---|---|---|---|
| B-PER DQN | 0.8 | {a} | 0.61 ± 0.02 |

## Generalisation

| algorithm | random greedy: success | ratio | warehouse greedy: success | ratio |
|---|---|---|---|---|
| DQN | 0.22 ± 0.07 | 1.00 ± 0.00 | 0.25 ± 0.17 | {b} |
"""


def test_cells_are_keyed_by_table_row_and_column_and_repeated_headers_are_told_apart():
    found = compare_sweep_tables.cells(TABLE.format(a="0.37 ± 0.04", b="1.01 ± 0.01"))
    assert found[("Table 4: completion rate, paper-10", "B-PER DQN", "50: ours")] == (0.37, 0.04)
    assert found[("Generalisation", "DQN", "random greedy: success / ratio")] == (1.0, 0.0)
    assert found[("Generalisation", "DQN", "warehouse greedy: success / ratio")] == (1.01, 0.01)
    assert len(found) == 6  # "0.8" (the paper's figure) is no mean ± std cell


def test_welch_z_against_seed_noise():
    assert compare_sweep_tables.welch_z((0.37, 0.04), (0.37, 0.04), 5, 5) == 0
    z = compare_sweep_tables.welch_z((0.37, 0.04), (0.45, 0.04), 5, 5)
    assert abs(z - 0.08 / (0.04 * (2 / 5) ** 0.5)) < 1e-9 and z > 3
    assert compare_sweep_tables.welch_z((300.0, 0.0), (299.0, 0.0), 5, 5) == float("inf")


def test_the_script_flags_a_figure_outside_seed_noise(tmp_path):
    old, new = tmp_path / "old.md", tmp_path / "new.md"
    old.write_text(TABLE.format(a="0.37 ± 0.04", b="1.01 ± 0.01"))
    new.write_text(TABLE.format(a="0.60 ± 0.04", b="1.01 ± 0.01"))
    script = Path(compare_sweep_tables.__file__)
    done = subprocess.run([sys.executable, script, old, new], capture_output=True, text=True, check=True)
    assert "6 figures compared" in done.stdout and "outside seed noise): 1" in done.stdout
    assert "outside: Table 4: completion rate, paper-10 / B-PER DQN / 50: ours" in done.stdout
    missing = subprocess.run([sys.executable, script, old, tmp_path / "nope.md"], capture_output=True, text=True)
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "nope.md" in missing.stderr
