"""Hypothesis strategies shared by the tests: random valid layouts of modest size."""

from __future__ import annotations

from hypothesis import strategies as st

from agv_mujoco.maps.generators import random_layout


@st.composite
def layouts(draw, min_side: int = 2, max_side: int = 12, max_density: float = 0.35):
    rows = draw(st.integers(min_side, max_side))
    cols = draw(st.integers(min_side, max_side))
    density = draw(st.floats(0.0, max_density))
    seed = draw(st.integers(0, 2**31 - 1))
    return random_layout(rows, cols, density, seed=seed)
