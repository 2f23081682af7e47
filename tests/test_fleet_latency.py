"""Latency compensation: with 60 ms between a wheel command and the motors, the controller brakes and steers on the
pose the queued commands will reach, so a move takes about its nominal time plus the latency, without overshoot."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.builder import cell_centre

pytestmark = pytest.mark.mujoco

LAYOUT = Layout.from_text("S.....\n......\n.....G\n")


def _move_right(**physics) -> tuple[float, float, dict]:
    """Seconds of one 1 m move, the largest distance past the target centre (m) and the move's details."""
    world = MujocoWorld(PhysicsConfig(**physics))
    world.reset(LAYOUT, (1, 1), np.random.default_rng(0))
    target = cell_centre(LAYOUT, (1, 2))[0]
    furthest = [-np.inf]
    world.controller.tick_hooks.append(lambda: furthest.__setitem__(0, max(furthest[0], world.controller.pose()[0])))
    result = world.move(3)
    return result.details["move_time"], furthest[0] - target, result.details


@pytest.mark.parametrize("latency", [0.06, 0.2])
def test_compensated_moves_take_the_nominal_time_plus_the_latency_without_overshoot(latency):
    nominal, _, _ = _move_right()
    seconds, overshoot, details = _move_right(actuator_latency=latency)
    assert not details["timeout"] and details["contacts"] == 0
    assert seconds <= nominal + latency + 0.05
    error_m, error_deg = details["pose_error"]
    assert overshoot < 0.005 and error_m < 0.02 and error_deg < 0.5
    uncompensated, late_overshoot, _ = _move_right(actuator_latency=latency, latency_compensation=False)
    assert uncompensated > nominal + 2 * latency  # braking late: past the centre and back (0.2 s: a timeout)
    assert late_overshoot > 0.02


def test_without_latency_compensation_changes_nothing():
    assert _move_right() == _move_right(latency_compensation=False)
