"""The held-out set is fixed, covers every family the issue names, and is not what the training mix produces."""

from __future__ import annotations

import numpy as np

from agv_mujoco.experiments.heldout import FAMILIES, held_out_layouts, table
from agv_mujoco.maps.specs import resolve


def test_held_out_layouts_are_fixed_and_span_the_sizes() -> None:
    for family in FAMILIES:
        a, b = held_out_layouts(family, per_size=2), held_out_layouts(family, per_size=2)
        assert a == b
    sides = {layout.rows for layout in held_out_layouts("warehouse", per_size=1)}
    assert sides == {10, 20, 30, 50}


def test_held_out_layouts_are_not_drawn_by_a_training_run() -> None:
    held = {(layout.shape, layout.obstacles.tobytes()) for family in ("warehouse", "random")
            for layout in held_out_layouts(family, per_size=3)}
    for seed in range(3):  # a training run's env draws its layouts from default_rng(seed)
        rng = np.random.default_rng(seed)
        source = resolve("mix:10-30")
        drawn = [source.sample(rng) for _ in range(50)]
        assert not any((layout.shape, layout.obstacles.tobytes()) in held for layout in drawn)


def test_table_has_one_row_per_family_and_names_the_extra_information() -> None:
    row = {"success_rate": 1.0, "optimal_ratio": {"mean": 1.0}, "localisation": "grid: exact cell",
           "cap_rule": "the map's default, the larger, for every planner"}
    lines = table({"maze": {"bug2": row, "mapping": row}}, ["maze"])
    assert lines[1].startswith("maze") and "1.000 / 1.00" in lines[1]
    assert "own cell" in lines[-1]
    assert "localisation grid: exact cell" in lines[-2] and "for every planner" in lines[-2]


def test_validation_layouts_are_other_layouts_of_the_same_families() -> None:
    for family in FAMILIES:
        held = held_out_layouts(family, per_size=3)
        validation = held_out_layouts(family, per_size=3, split="validation")
        assert validation == held_out_layouts(family, per_size=3, split="validation")
        assert [layout.rows for layout in validation] == [layout.rows for layout in held]
        held_grids = {(layout.shape, layout.obstacles.tobytes()) for layout in held}
        same = sum((v.shape, v.obstacles.tobytes()) in held_grids for v in validation)
        # The warehouse generator has few shelf plans per size (all 10x10 ones are alike): only its tasks differ.
        assert same == 0 if family != "warehouse" else same < len(validation)
