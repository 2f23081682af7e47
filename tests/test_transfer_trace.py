"""first_divergence and Trace figures on hand-made traces: which step, which cause, what a physical event explains."""

from agv_mujoco.runs.transfer_trace import StepRecord, Trace, first_divergence


def obs(*sensed: int) -> tuple[float, ...]:
    return (1.0, -1.0, *(float(v) for v in sensed))


def step(before, action, after, sensed=(0, 0, 0, 0), blocked=False, timeout=False, contacts=0, physical=True):
    physics = {"move_time": 1.0, "pose_error": (0.01, 0.5), "contacts": contacts,
               "timeout": timeout} if physical else {}
    return StepRecord(before, obs(*sensed), action, after, blocked, 0.02, physics, [0.9] * 4 if physical else None)


def grid_trace(*steps: StepRecord) -> Trace:
    return Trace("grid", steps[0].cell_before, list(steps), True)


def physical_trace(*steps: StepRecord) -> Trace:
    return Trace("mujoco", steps[0].cell_before, list(steps), True)


def straight(physical: bool, **changes) -> list[StepRecord]:
    """Three moves right from (0, 0); `changes` maps a 0-based index to the keyword overrides of that step."""
    out = []
    for i in range(3):
        kwargs = {"physical": physical, **changes.get(f"s{i}", {})}
        out.append(step((0, i), 3, kwargs.pop("after", (0, i + 1)), **kwargs))
    return out


def test_identical_traces_do_not_diverge():
    assert first_divergence(grid_trace(*straight(False)), physical_trace(*straight(True))) is None


def test_a_different_sensed_value_is_a_sensing_mismatch_at_its_step():
    mujoco = physical_trace(*straight(True, s1={"sensed": (-1, 0, 0, 0)}))
    d = first_divergence(grid_trace(*straight(False)), mujoco)
    assert (d.step, d.cause, d.cause_step) == (2, "sensing", 2)
    assert d.grid["sensed"] == [0, 0, 0, 0] and d.mujoco["sensed"] == [-1, 0, 0, 0]
    assert d.mujoco["cell"] == [0, 1] and "ranges" in d.mujoco and "ranges" not in d.grid


def test_a_move_that_ends_elsewhere_without_an_event_is_motion():
    mujoco = physical_trace(*straight(True, s2={"after": (1, 2)}))
    d = first_divergence(grid_trace(*straight(False)), mujoco)
    assert (d.step, d.cause) == (3, "motion")


def test_a_timeout_earlier_is_blamed_for_the_sensing_it_disturbed():
    mujoco = physical_trace(*straight(True, s0={"timeout": True}, s2={"sensed": (0, 0, -1, 0)}))
    d = first_divergence(grid_trace(*straight(False)), mujoco)
    assert (d.step, d.cause, d.cause_step) == (3, "timeout", 1)


def test_a_contact_on_the_divergent_step_is_the_cause():
    mujoco = physical_trace(*straight(True, s1={"contacts": 1, "after": (0, 1)}))
    d = first_divergence(grid_trace(*straight(False)), mujoco)
    assert (d.step, d.cause, d.cause_step) == (2, "contact", 2)


def test_a_wrong_reading_then_a_crash_on_the_same_step_is_sensing():
    """A phantom free cell: the physical AGV drives into the shelf the grid knows is there."""
    mujoco = physical_trace(*straight(True, s1={"after": (0, 1), "contacts": 1, "timeout": True}))
    grid = straight(False)
    grid[1] = step((0, 1), 3, (0, 1), sensed=(0, 0, 0, -1), blocked=True, physical=False)
    d = first_divergence(grid_trace(*grid), mujoco)
    assert (d.step, d.cause, d.cause_step) == (2, "sensing", 2)


def test_an_event_that_changes_nothing_is_not_a_divergence():
    mujoco = physical_trace(*straight(True, s1={"contacts": 2}))
    assert first_divergence(grid_trace(*straight(False)), mujoco) is None


def test_another_action_on_the_same_observation_is_named_policy():
    grid = straight(False)
    mujoco = straight(True)
    mujoco[1] = step((0, 1), 1, (1, 1))
    d = first_divergence(grid_trace(*grid), physical_trace(*mujoco))
    assert (d.step, d.cause) == (2, "policy")


def test_figures_skip_blocked_moves_in_the_physics_means():
    steps = straight(True)
    steps.insert(1, StepRecord((0, 1), obs(0, 0, 0, -1), 0, (0, 1), True, 0.0,
                               {"move_time": 0.0, "pose_error": (0.0, 0.0), "contacts": 0,
                                "timeout": False}))
    trace = physical_trace(*steps)
    figures = trace.figures()
    assert figures["steps"] == 4 and figures["blocked"] == 1
    assert figures["sim_time_per_move_s"] == 1.0 and figures["pose_error_mean_m"] == 0.01
    assert trace.path == [(0, 0), (0, 1), (0, 2), (0, 3)]
    assert set(grid_trace(*straight(False)).figures()) == {"success", "steps", "blocked"}
