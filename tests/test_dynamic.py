"""People and forklifts in the aisles (issue 29): one option set, the same trajectories in both worlds, sensed only
by the AGV's sensors, contacts counted once and attributed, Eq. 3's obstacle term, and nothing changed without them."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.envs import mdp
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig, RewardTerms
from agv_mujoco.envs.memory import EpisodeMemory
from agv_mujoco.maps.dynamic import DynamicConfig, parse_dynamic, split_dynamic, with_dynamic
from agv_mujoco.maps.layout import LayoutError
from agv_mujoco.maps.scan import read_hits
from agv_mujoco.maps.specs import resolve
from agv_mujoco.worlds import WAIT
from agv_mujoco.worlds.dynamic.events import ContactLedger, StepEvents
from agv_mujoco.worlds.dynamic.geometry import FORKLIFT, PERSON, covered_cells, distances, half_extents
from agv_mujoco.worlds.grid import GridWorld

SPEC = "warehouse-20x30+dynamic:people=4,forklifts=1"


def test_option_set_round_trips_through_the_map_spec():
    config = parse_dynamic("people=4,forklifts=1,speed=1.2,reactive=false")
    assert config == DynamicConfig()
    changed = DynamicConfig(people=8, forklifts=2, reactive=True, speed=1.0)
    spec = with_dynamic("warehouse:20x30@2", changed)
    assert spec == "warehouse:20x30@2+dynamic:people=8,forklifts=2,speed=1,reactive=true"
    assert split_dynamic(spec) == ("warehouse:20x30@2", changed)
    source = resolve(spec)
    assert source.dynamic == changed and source.cell_size == 2.0 and source.spec == spec
    assert resolve("warehouse-20x30+dynamic").dynamic == DynamicConfig()
    assert resolve("warehouse-20x30").dynamic is None


@pytest.mark.parametrize(("spec", "words"), [("paper-10+dynamic:people=-1", "people"),
                                             ("paper-10+dynamic:walkers=3", "walkers"),
                                             ("paper-10+dynamic:forklift_speed=3", "forklift_speed")])
def test_bad_options_name_what_is_wrong(spec, words):
    with pytest.raises(LayoutError, match=words):
        resolve(spec)


def test_without_moving_obstacles_the_static_world_and_reward_are_untouched():
    env = AGVEnv("warehouse-20x30", task="random", mdp_config=MDPConfig(observation="memory"))
    _, info = env.reset(seed=0)
    assert type(env.world) is GridWorld and "dynamic" not in info
    assert env._memory.hits.dtype == np.int32
    _, _, _, _, info = env.step(0)
    assert type(info["reward_terms"]) is RewardTerms and "dynamic" not in info
    with pytest.raises(ValueError, match="0..3"):
        env.step(WAIT)


def test_grid_obstacles_occupy_the_cells_their_bodies_overlap():
    layout = resolve("warehouse-20x30").sample(np.random.default_rng(0))
    kinds = np.array([PERSON, FORKLIFT])
    half = half_extents(kinds, 1.0)
    # A person at a cell centre covers that cell; one on the line between two cells covers both. A forklift
    # lying along x on a cell centre covers the cell and the two beside it along its length.
    xy = np.array([[0.5, layout.rows - 0.5], [10.5, layout.rows - 1.5]])
    covered = covered_cells(layout, kinds, xy, np.zeros(2), half)
    assert covered[0, 0] and covered[1, 9:12].all() and covered.sum() == 4
    covered = covered_cells(layout, kinds[:1], np.array([[1.0, layout.rows - 0.5]]), np.zeros(1), half[:1])
    assert np.argwhere(covered).tolist() == [[0, 0], [0, 1]]
    gap = distances((0.5, layout.rows - 2.5), kinds[:1], xy[:1], np.zeros(1), half[:1])
    assert gap[0] == pytest.approx(2.0 - 0.25 - 0.31)


def test_ledger_counts_a_long_contact_once_and_blames_who_moved():
    ledger, events = ContactLedger(2, 0.5), StepEvents()
    far, touch = np.array([3.0, 3.0]), np.array([-0.1, 3.0])
    for gap, moving in ((far, False), (touch, False), (touch, False), (touch, True), (far, True), (touch, True)):
        ledger.observe(events, gap, gap <= 0, moving)
    assert (events.obstacle_contacts, events.agv_contacts, events.near_misses) == (1, 1, 2)
    assert events.min_distance == pytest.approx(-0.1)


def test_memory_learns_that_a_cell_is_free_again():
    """A person seen in a cell for five scans, then gone: with the dynamic decay the next scan frees the cell; the
    static world's plain counts need five."""
    angles = np.array([0.0, np.pi])
    seen = read_hits((0.0, 0.0), angles, np.array([2.5, 8.0]), 8.0)  # east: a hit at the face 2.5 cells away
    clear = read_hits((0.0, 0.0), angles, np.array([8.0, 8.0]), 8.0)
    for decay, scans_to_free in ((0.5, 1), (1.0, 5)):
        memory = EpisodeMemory((20, 20), 9, 8.0, evidence_decay=decay)
        for step in range(5):
            memory.record(step, (10, 10), (0.0, 0.0), angles, seen, 8.0)
        assert memory.window((10, 10), (0, 0))[0][4, 7] == -1.0
        for step in range(5, 5 + scans_to_free):
            assert memory.window((10, 10), (0, 0))[0][4, 7] == -1.0
            memory.record(step, (10, 10), (0.0, 0.0), angles, clear, 8.0)
        assert memory.window((10, 10), (0, 0))[0][4, 7] == 0.5


def test_obstacle_term_joins_the_sum_before_rho():
    config = MDPConfig()
    terms = mdp.reward((5, 5), (5, 6), (0, 9), False, 1, (10, 10), config)
    penalised = mdp.with_obstacle_penalty(terms, 1, 2, -5.0, -1.0, config)
    assert penalised.r5 == -7.0
    assert penalised.total == pytest.approx(terms.total - 7.0 / 20)


def test_grid_senses_a_standing_person_through_neighbours_and_lidar():
    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0,dwell=1000", task="random",
                 mdp_config=MDPConfig(observation="memory"))
    env.reset(seed=0)
    world = env.world
    person = tuple(int(v) for v in np.argwhere(world.occupied)[0])
    free = next((person[0] + dr, person[1] + dc) for dr, dc in ((0, -1), (0, 1), (1, 0), (-1, 0))
                if env.layout.is_free((person[0] + dr, person[1] + dc)))
    action = [(-1, 0), (1, 0), (0, -1), (0, 1)].index((person[0] - free[0], person[1] - free[1]))
    world._cell = free
    assert world.sense()[action] == -1
    env._observe()
    mask = env.action_masks()  # the person blocks that move; WAIT, the fifth action, is always allowed
    assert mask.shape == (env.action_space.n,) == (5,) and mask[action] == 0 and mask[WAIT] == 1
    clear = GridWorld()
    clear.reset(env.layout, free, np.random.default_rng(0))
    assert clear.sense()[action] == 0
    beam = {0: 8, 1: 24, 2: 16, 3: 0}[action]  # the 32-beam LiDAR's beam nearest to that direction
    assert world.scan(32, 8.0).ranges[beam] == pytest.approx(0.77, abs=0.01)  # the person's outline, 5.6 deg off
    assert world.scan(32, 8.0).ranges[beam] < clear.scan(32, 8.0).ranges[beam]
    result = world.move(action)
    assert result.blocked and result.cell == free


@pytest.mark.mujoco
def test_both_worlds_move_the_same_obstacles_for_a_seed():
    envs = [AGVEnv(SPEC, world=w, task="random") for w in ("grid", "mujoco")]
    for env in envs:
        env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        action = int(rng.integers(5))
        infos = [env.step(action)[4] for env in envs]
        (grid_xy, grid_yaw), (phys_xy, phys_yaw) = (env.world.poses() for env in envs)
        np.testing.assert_array_equal(grid_xy, phys_xy)
        np.testing.assert_array_equal(grid_yaw, phys_yaw)
        assert infos[0]["cell"] == infos[1]["cell"]
    assert len(grid_xy) == 5 and np.abs(grid_xy - envs[0].world.traffic.poses(0)[0]).max() > 1.0  # they moved


@pytest.mark.mujoco
def test_a_person_blocks_the_rangefinder_and_a_lidar_beam():
    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0", world="mujoco", task="random")
    env.reset(seed=0)
    world = env.world
    x, y, _ = world.controller.pose()
    before_sense, before_scan = world.sense(), world.scan(32, 8.0).ranges.copy()
    world.movers.place(np.array([[x + 1.0, y]]), np.zeros(1))  # in the cell to the right (+x)
    import mujoco

    mujoco.mj_forward(world.model, world.data)
    world._ranges_time = None
    assert before_sense[3] != -1 and world.sense()[3] == -1
    ranges = world.scan(32, 8.0).ranges
    assert ranges[0] == pytest.approx(0.75, abs=0.05) and ranges[0] < before_scan[0]  # beam 0 points just above +x


@pytest.mark.mujoco
def test_a_person_walking_into_a_standing_agv_is_one_contact_not_its_fault():
    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0", world="mujoco", task="random")
    env.reset(seed=0)
    world = env.world
    x, y, _ = world.controller.pose()
    world.traffic.poses = lambda tau, agv=None: (np.array([[x + 0.4, y]]), np.zeros(1))  # leaning on the AGV
    _, reward, _, _, info = env.step(WAIT)
    _, _, _, _, info = env.step(WAIT)
    assert info["dynamic"]["obstacle_contacts"] == 1 and info["dynamic"]["agv_contacts"] == 0
    assert info["waited"] and info["move_time"] >= world.traffic.step_seconds - 0.03 and "pose_error" in info
    assert info["reward_terms"].r5 <= 0 and info["dynamic"]["min_distance"] <= 0


@pytest.mark.parametrize("name", ["stop_wait", "directional_wait", "replan", "reservations"])
def test_dynamic_baselines_reach_goals_and_report_the_obstacle_metrics(name):
    from agv_mujoco.agents.baseline_registry import make_baseline
    from agv_mujoco.runs.evaluation import evaluate

    report = evaluate(make_baseline(name, MDPConfig(observation="memory")), "warehouse:20x20+dynamic:people=3",
                      tasks=4, seed=0, task="random")
    d = report["dynamic"]
    assert report["success_rate"] == 1.0 and d["success_rate"] == 1.0 and d["driven_m"] > 0
    assert set(d) >= {"collision_rate", "hit_while_standing_rate", "near_misses_per_100m", "time_ratio", "timeouts"}
    assert all("dynamic" in e for e in report["episodes"]) and d["time_ratio"]["min"] >= 1.0


@pytest.mark.parametrize("command", ["eval", "transfer"])
def test_the_untrained_baseline_gets_the_wait_among_moving_obstacles(command, tmp_path):
    """`--policy baseline:untrained` on a map with people: the network has the fifth output (wait) the env takes,
    as a policy trained there has, and its episodes run in every world the command drives."""
    import json

    from agv_mujoco.cli import main

    out = tmp_path / "u.json"
    assert main([command, "--policy", "baseline:untrained", "--map", "warehouse:20x20", "--dynamic", "people=2",
                 "--task", "random", "--tasks", "1", "--max-steps", "8", "--json", str(out), "--no-progress"]) == 0
    report = json.loads(out.read_text())
    episodes = report["episodes"]
    assert episodes and all("error" not in e for e in episodes)
    assert ("dynamic" in report) if command == "eval" else ("dynamic" in report["summary"])


def test_stop_and_wait_halts_beside_a_moving_person():
    from agv_mujoco.agents.baseline_registry import make_baseline

    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0", task="random",
                 mdp_config=MDPConfig(observation="memory"))
    obs, _ = env.reset(seed=0)
    baseline = make_baseline("stop_wait", MDPConfig(observation="memory"))
    baseline.start_episode(env)
    world = env.world
    person = tuple(int(v) for v in np.argwhere(world.occupied)[0])
    baseline.floor.seen_free[person] = True  # an earlier scan saw the person's cell free: now they stand in it
    world._cell = next((person[0] + dr, person[1] + dc) for dr, dc in ((0, -1), (0, 1), (1, 0), (-1, 0))
                       if env.layout.is_free((person[0] + dr, person[1] + dc)))
    obs = env._observe()
    assert baseline.act(obs, action_mask=env.action_masks()) == WAIT and baseline.floor.moving.sum() >= 1
    baseline.floor.seen_free[person] = False  # never seen free: a shelf to it, so it plans a move
    assert baseline.act(obs, action_mask=env.action_masks()) != WAIT


@pytest.mark.slow
def test_the_option_set_is_recorded_in_config_json_and_restored_on_resume(tmp_path, capsys):
    import json

    from cli_helpers import agv

    from agv_mujoco.agents import load_policy

    out = tmp_path / "run"
    code, _, err = agv(capsys, "train", "--map", "paper-10", "--dynamic", "people=2,forklifts=0", "--episodes", "2",
                       "--set", "mdp.max_steps=15", "--out", str(out), "--no-progress")
    assert code == 0, err
    assert json.loads((out / "config.json").read_text())["map"] == "paper-10+dynamic:people=2,forklifts=0"
    code, _, err = agv(capsys, "train", "--out", str(out), "--episodes", "3", "--resume", "--no-progress")
    assert code == 0, err
    assert json.loads((out / "config.json").read_text())["map"] == "paper-10+dynamic:people=2,forklifts=0"
    assert len((out / "metrics.csv").read_text().splitlines()) == 4
    assert load_policy(out / "policy.pt").actions[-1] == "wait"  # the resumed env still had the people (and WAIT)


@pytest.mark.parametrize("planner", ["prioritised", "pibt"])
def test_fleet_plans_around_sensed_people_without_agv_collisions(planner):
    from agv_mujoco.fleet import make_planner, run_grid

    layout = resolve("warehouse-20x30").sample(np.random.default_rng(0))
    config = DynamicConfig(people=8, forklifts=0)
    run = run_grid(layout, 8, make_planner(planner), 150, seed=0, dynamic=config)
    report, fleet = run.report, run.fleet
    assert report["collisions"]["total"] == 0 and report["tasks_completed"] > 0
    assert report["dynamic"]["people"] == 8 and report["dynamic"]["driven_m"] > 0
    # No AGV is sent into a sensed person's cell (it may stay in its own).
    blocked = set(fleet.obstacles.blocked_horizon(fleet.cells))
    again = make_planner(planner)
    again.reset(fleet, 0)
    step = {0: -fleet.cols, 1: fleet.cols, 2: -1, 3: 1, 4: 0}
    targets = [cell + step[action] for cell, action in zip(fleet.cells.tolist(), again.plan(fleet).tolist(),
                                                             strict=True) if action != 4]
    assert blocked and not blocked & set(targets)


def test_waiting_is_no_revisit_and_costs_less_than_a_contact():
    from agv_mujoco.agents.presets import preset_mdp

    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0", task="random",
                 mdp_config=preset_mdp("generalist"))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(WAIT)
    assert info["reward_terms"].revisit == 0.0 and info["waited"]
    assert reward > DynamicConfig().contact_reward / 5


@pytest.mark.mujoco
@pytest.mark.slow
def test_transfer_reports_both_worlds_obstacle_metrics_for_a_policy_that_waits():
    from agv_mujoco.agents.baseline_registry import untrained_policy
    from agv_mujoco.runs.transfer import divergence_lines, summary_lines, transfer

    policy = untrained_policy(MDPConfig(observation="memory"), actions=5)
    report = transfer(policy, "warehouse:12x16+dynamic:people=2,forklifts=1", tasks=2, seed=1, max_steps=6)
    assert set(report["summary"]["dynamic"]) == {"grid", "mujoco"}
    assert report["summary"]["dynamic"]["grid"]["driven_m"] >= 0
    assert summary_lines(report) and isinstance(divergence_lines(report), list)


@pytest.mark.parametrize(("actions", "spec"), [(4, "warehouse:12x16+dynamic:people=2"), (5, "warehouse:12x16")])
def test_a_policy_acts_where_the_env_has_one_action_more_or_less(actions, spec):
    """The shipped 4-action generalist among moving obstacles (whose env adds a wait), and a policy trained with them
    (5 actions) on a static map, which then never waits."""
    from agv_mujoco.agents.baseline_registry import untrained_policy
    from agv_mujoco.runs.evaluation import evaluate

    policy = untrained_policy(MDPConfig(observation="memory"), actions=actions)
    report = evaluate(policy, spec, tasks=2, seed=0, task="random", max_steps=10)
    assert report["tasks"] == 2 and all(e["steps"] <= 10 for e in report["episodes"])
    assert ("dynamic" in report) == ("+dynamic" in spec)


def test_an_agv_pushed_off_the_map_ends_its_episode_as_a_failure(monkeypatch):
    """A forklift can push the physical AGV through a wall; the env ends the episode there instead of reading a
    cell off the map (here the world is made to report such a cell)."""
    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0", task="random",
                 mdp_config=MDPConfig(observation="memory"))
    env.reset(seed=0)
    monkeypatch.setattr(type(env.world), "true_cell", property(lambda world: (0, env.layout.cols)))
    _, reward, terminated, truncated, info = env.step(WAIT)
    assert terminated and not truncated and info["left_map"] and not info["success"]
    assert np.isfinite(reward)
