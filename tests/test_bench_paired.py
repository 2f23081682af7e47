"""scripts/bench/paired.py, the measurement every benchmark shares: figures within a round, rounds interleaved in a
rotated order, and a verdict only when the spread over rounds allows one."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts" / "bench"))
import paired  # noqa: E402


def synthetic(rates_a: list[float], rates_b: list[float]) -> tuple[list[dict], paired.Side, paired.Side]:
    """Rounds whose samples did 100 units of work at the given rates (CPU time; wall twice as long)."""
    a, b = (paired.Side(name, lambda: None, {"python": "3"}) for name in ("a", "b"))
    samples = [{"a": paired.Sample(100, 100 / ra, 200 / ra), "b": paired.Sample(100, 100 / rb, 200 / rb)}
               for ra, rb in zip(rates_a, rates_b, strict=True)]
    return samples, a, b


def test_a_clear_win_is_met_even_when_the_machine_slows_both_sides_between_rounds() -> None:
    # The machine's speed halves from round to round; within each round A is 1.2x B.
    samples, a, b = synthetic([120, 60, 30, 120, 60], [100, 50, 25, 100, 50])
    figure = paired.ratio(samples, a, b, "a / b", paired.Target(1.1))
    assert figure.spread().median == pytest.approx(1.2)
    assert figure.verdict == "met"


def test_a_clear_loss_is_not_met() -> None:
    samples, a, b = synthetic([70, 72, 75, 71, 69], [100, 100, 100, 100, 100])
    assert paired.ratio(samples, a, b, "a / b", paired.Target(0.8)).verdict == "not met"


def test_a_spread_across_the_target_is_inconclusive_whatever_the_median() -> None:
    samples, a, b = synthetic([70, 95, 85, 100, 75], [100] * 5)  # median 0.85, quartiles 0.75 and 0.95
    figure = paired.ratio(samples, a, b, "a / b", paired.Target(0.8))
    assert figure.spread() == paired.Spread(0.85, 0.75, 0.95)
    assert figure.verdict == "inconclusive"


def test_an_upper_limit_reads_the_other_quartile() -> None:
    samples, a, b = synthetic([100] * 4, [109, 110, 111, 112])  # A takes 9-12 % longer than B
    assert paired.overhead(samples, a, b, "a vs b", paired.Target(15.0, at_least=False)).verdict == "met"
    assert paired.overhead(samples, a, b, "a vs b", paired.Target(10.0, at_least=False)).verdict == "inconclusive"
    assert paired.overhead(samples, a, b, "a vs b", paired.Target(8.0, at_least=False)).verdict == "not met"


def test_cpu_and_wall_figures_are_kept_apart_and_the_verdict_reads_its_basis() -> None:
    a = paired.Side("a", lambda: None, {})
    b = paired.Side("b", lambda: None, {})
    # A is faster on the CPU clock, slower on the wall clock (it waited for something).
    samples = [{"a": paired.Sample(1, 1.0, 3.0), "b": paired.Sample(1, 2.0, 2.0)}] * 3
    assert paired.ratio(samples, a, b, "cpu", paired.Target(1.5)).verdict == "met"
    assert paired.ratio(samples, a, b, "wall", paired.Target(1.0), basis="wall").verdict == "not met"


def test_rounds_interleave_the_sides_in_a_rotated_order_after_the_warm_up() -> None:
    calls = []

    def side(name: str) -> paired.Side:
        return paired.Side(name, lambda: calls.append(name) or paired.Sample(1, 1, 1), {})

    out = paired.rounds([side("a"), side("b"), side("c")], repeats=3, warmup=1)
    assert calls == ["a", "b", "c", "a", "b", "c", "b", "c", "a", "c", "a", "b"]
    assert [list(r) for r in out] == [["a", "b", "c"]] * 3


def test_figures_survive_the_json_that_all_py_collects() -> None:
    samples, a, b = synthetic([120, 121, 119], [100, 100, 100])
    figure = paired.ratio(samples, a, b, "a / b", paired.Target(1.1))
    again = paired.Figure.from_json(figure.to_json())
    assert again.verdict == figure.verdict == "met" and again.spread("wall") == figure.spread("wall")
    assert again.sides == {"a": {"python": "3"}, "b": {"python": "3"}}
