"""The "memory" observation: the AGV's own map and visits, hand-checked on a 3x3 map, kept across steps, the same in
the vector env (grid == physics for it: tests/test_lidar.py), and the revisit reward it enables."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import GOAL_DIMS, OBS_DIM, MDPConfig, observation_dim
from agv_mujoco.envs.vector_env import GridVectorEnv
from agv_mujoco.maps.generators import random_layout, warehouse_layout
from agv_mujoco.maps.layout import Layout

UP, DOWN, LEFT, RIGHT = range(4)
X, F, U, G = -1.0, 0.5, 0.0, 1.0  # obstacle, free, unknown, goal


def _split(obs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    window = obs[OBS_DIM + GOAL_DIMS:].reshape(2, k, k)
    return window[0], window[1]


def _tiny() -> Layout:
    """3x3, a shelf in the centre, the AGV in the bottom-right corner, the goal top-left."""
    obstacles = np.zeros((3, 3), dtype=bool)
    obstacles[1, 1] = True
    return Layout(obstacles, start=(2, 2), goal=(0, 0))


def test_memory_window_on_a_hand_checked_map():
    """From (2, 2) with a 3x3 window: the shelf at (1, 1) and the walls east and south are hits, the two free
    neighbours are free, and the south-east corner cell is unknown: every beam towards it leaves the map through the
    east or south wall first.  The visit channel holds one visit, on the AGV's own cell."""
    config = MDPConfig(observation="memory", local_size=3)
    env = AGVEnv(_tiny(), mdp_config=config)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (observation_dim(config),) == (OBS_DIM + GOAL_DIMS + 2 * 9,)
    remembered, visits = _split(obs, 3)
    np.testing.assert_array_equal(remembered, [[X, F, X], [F, F, X], [X, X, U]])
    np.testing.assert_array_equal(visits, [[0, 0, 0], [0, 0.5, 0], [0, 0, 0]])

    obs, *_ = env.step(UP)  # to (1, 2): the goal (0, 0) is two columns west, outside the 3x3 window
    remembered, visits = _split(obs, 3)
    np.testing.assert_array_equal(remembered, [[F, F, X], [X, F, X], [F, F, X]])
    np.testing.assert_array_equal(visits, [[0, 0, 0], [0, 0.5, 0], [0, 0.5, 0]])

    obs, *_ = env.step(DOWN)  # back: the first cell now has two visits, the corner is still unknown
    remembered, visits = _split(obs, 3)
    np.testing.assert_array_equal(remembered, [[X, F, X], [F, F, X], [X, X, U]])
    np.testing.assert_array_equal(visits, [[0, 0.5, 0], [0, 0.75, 0], [0, 0, 0]])

    obs, *_ = env.step(RIGHT)  # blocked by the wall: the AGV stays, and a step spent there counts as a visit
    np.testing.assert_array_equal(_split(obs, 3)[1], [[0, 0.5, 0], [0, 0.875, 0], [0, 0, 0]])
    obs, _ = env.reset(seed=0)  # a new episode forgets
    np.testing.assert_array_equal(_split(obs, 3)[1], [[0, 0, 0], [0, 0.5, 0], [0, 0, 0]])


def _truth(layout: Layout, cell: tuple[int, int], k: int) -> np.ndarray:
    """The map's k x k window around `cell`: -1 shelf or off the map, 0.5 free, 1 the goal."""
    half, truth = k // 2, np.full((k, k), X)
    for i in range(k):
        for j in range(k):
            r, c = cell[0] + i - half, cell[1] + j - half
            if 0 <= r < layout.rows and 0 <= c < layout.cols and not layout.obstacles[r, c]:
                truth[i, j] = G if (r, c) == layout.goal else F
    return truth


def test_memory_is_true_and_keeps_what_the_current_scan_no_longer_shows():
    """Under random moves on a cluttered map, every cell the memory shows as known is what the map holds there;
    every cell the same step's "local" window knows, the memory knows; and cells seen earlier but hidden now stay
    known, so the memory shows strictly more than the window at some steps."""
    layout = random_layout(14, 14, 0.3, seed=2)
    memory_env = AGVEnv(layout, mdp_config=MDPConfig(observation="memory"), task="random")
    local_env = AGVEnv(layout, mdp_config=MDPConfig(observation="local"), task="random")
    memory_obs, info = memory_env.reset(seed=1)
    local_obs, _ = local_env.reset(seed=1)
    rng, more = np.random.default_rng(1), 0
    for _ in range(60):
        remembered, _ = _split(memory_obs, 9)
        window = local_obs[OBS_DIM + GOAL_DIMS:].reshape(9, 9)
        known = remembered != U
        np.testing.assert_array_equal(remembered[known], _truth(memory_env.layout, info["cell"], 9)[known])
        assert (known | (window == U)).all()
        more += int((known & (window == U)).sum())
        action = int(rng.integers(4))
        memory_obs, _, done, _, info = memory_env.step(action)
        local_obs, *_ = local_env.step(action)
        if done:
            break
    assert more > 0


def test_the_overview_on_a_hand_checked_map():
    """3x3 blocks of 3x3 cells around (2, 2) of the tiny map: the AGV's own block holds exactly the 3x3 window
    checked above (5 obstacles: the shelf and four wall cells; 3 free; the unknown corner; 1 visited cell), and the
    blocks south and east of it lie wholly beyond the walls, where no beam reaches."""
    config = MDPConfig(observation="memory", local_size=3, memory_overview=3)
    env = AGVEnv(_tiny(), mdp_config=config)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (observation_dim(config),) == (OBS_DIM + GOAL_DIMS + 5 * 9,)
    overview = obs[OBS_DIM + GOAL_DIMS + 2 * 9:].reshape(3, 3, 3) * 9
    np.testing.assert_allclose(overview[:, 1, 1], [5, 3, 1], atol=1e-5)
    np.testing.assert_array_equal(overview[:, 2, :], 0)
    np.testing.assert_array_equal(overview[:, :, 2], 0)
    obs, *_ = env.step(UP)
    np.testing.assert_allclose(obs[OBS_DIM + GOAL_DIMS + 2 * 9:].reshape(3, 3, 3)[2] * 9,
                               [[0, 0, 0], [0, 2, 0], [0, 0, 0]], atol=1e-5)  # both visited cells in one block


def test_the_overview_is_true_to_the_map_and_to_the_visits():
    """Under random moves on a 30x30 warehouse, each block's obstacle fraction is at most its share of shelf and
    off-map cells, its free fraction at most its share of free cells (the memory is never wrong, only incomplete),
    and its visited fraction is exactly the share of its cells the AGV has stood on."""
    layout = warehouse_layout(30, 30, (2, 4), 1, 1, seed=3)
    b, k = 3, 9
    env = AGVEnv(layout, mdp_config=MDPConfig(observation="memory", memory_overview=b), task="random")
    obs, info = env.reset(seed=4)
    rng, stood = np.random.default_rng(4), {info["cell"]}
    for _ in range(80):
        overview = obs[OBS_DIM + GOAL_DIMS + 2 * k * k:].reshape(3, k, k)
        r0, c0 = info["cell"][0] - k * b // 2, info["cell"][1] - k * b // 2
        for i in range(k):
            for j in range(k):
                cells = [(r0 + i * b + u, c0 + j * b + v) for u in range(b) for v in range(b)]
                on_map = [(r, c) for r, c in cells if 0 <= r < layout.rows and 0 <= c < layout.cols]
                free = sum(not layout.obstacles[cell] for cell in on_map)
                assert overview[0, i, j] <= (b * b - free) / (b * b) + 1e-6
                assert overview[1, i, j] <= free / (b * b) + 1e-6
                assert overview[2, i, j] == pytest.approx(sum(cell in stood for cell in cells) / (b * b))
        obs, _, done, _, info = env.step(int(rng.integers(4)))
        stood.add(info["cell"])
        if done:
            break
    visited = obs[OBS_DIM + GOAL_DIMS + 2 * k * k:].reshape(3, k, k)[2]
    # this walk stays inside 27 x 27 cells of its end, so the overview holds every cell it stood on
    assert len(stood) > 10 and visited.sum() * b * b == pytest.approx(len(stood))


@pytest.mark.parametrize("overview", [0, 3])
def test_the_vector_env_gives_the_same_memory_observations(overview: int):
    """GridVectorEnv keeps one memory per sub-env, resets it with the sub-env and counts each step once, even when a
    reset of other sub-envs rebuilds every observation; with the overview too."""
    config = MDPConfig(observation="memory", max_steps=12, memory_overview=overview)
    vector = GridVectorEnv(2, map="random:10x10", mdp_config=config, task="random")
    singles = [AGVEnv("random:10x10", mdp_config=config, task="random") for _ in range(2)]
    obs, _ = vector.reset(seed=3)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=3 + i)[0])
    rng, ended = np.random.default_rng(0), [False, False]
    for _ in range(30):
        actions = rng.integers(4, size=2)
        obs, *_ = vector.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:  # NEXT_STEP autoreset: this step starts the sub-env's next episode
                expected, _ = env.reset()
                ended[i] = False
            else:
                expected, _, terminated, truncated, _ = env.step(int(actions[i]))
                ended[i] = terminated or truncated
            np.testing.assert_array_equal(obs[i], expected)


def test_the_memory_kind_is_validated():
    with pytest.raises(ValueError, match="corners"):
        MDPConfig(observation="memory", local_size=15, lidar_range=5.0)
    for kind, side in (("memory", 2), ("memory", 1), ("local", 3)):
        with pytest.raises(ValueError, match="memory_overview"):
            MDPConfig(observation=kind, memory_overview=side)
    with pytest.raises(ValueError, match="memory"):
        from agv_mujoco.envs.mdp import sensing_features
        from agv_mujoco.worlds.grid import grid_scan

        layout = _tiny()
        scan = grid_scan(layout, layout.start, 32, 8.0)
        sensing_features(layout.start, layout.goal, scan, 1.0, layout.centre(layout.start),
                         MDPConfig(observation="memory"))


def test_revisit_reward_charges_entering_a_cell_stood_on_before():
    """With revisit_reward -1: the first entry of a cell costs nothing extra, coming back to the start (stood on
    once) costs 0.5, a blocked move there (stood on twice) 0.75; the vector env charges the same."""
    config = MDPConfig(observation="memory", local_size=3, revisit_reward=-1.0)
    env = AGVEnv(_tiny(), mdp_config=config)
    env.reset(seed=0)
    revisits = [env.step(action)[4]["reward_terms"].revisit for action in (UP, DOWN, RIGHT)]
    assert revisits == [0.0, -0.5, -0.75]
    vector = GridVectorEnv(1, map=_tiny(), mdp_config=config)
    vector.reset(seed=0)
    assert [float(vector.step(np.array([a]))[4]["reward_terms"].revisit[0]) for a in (UP, DOWN, RIGHT)] == revisits
    with pytest.raises(ValueError, match="revisit_reward"):
        MDPConfig(observation="local", revisit_reward=-1.0)


def test_the_visit_decay_sets_both_the_visit_channel_and_the_revisit_charge():
    """At visit_decay 0.8 a cell stood on n times reads 1 - 0.8^n: the start reads 0.2 after the first step's
    record, and the charges of coming back (once) and bumping there (twice) are 0.2 and 0.36 x revisit_reward; the
    vector env gives the same.  A decay outside (0, 1), or one on a kind without a memory, is refused."""
    config = MDPConfig(observation="memory", local_size=3, revisit_reward=-10.0, visit_decay=0.8)
    env = AGVEnv(_tiny(), mdp_config=config)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(_split(obs, 3)[1], [[0, 0, 0], [0, 0.2, 0], [0, 0, 0]], atol=1e-6)
    steps = [env.step(action) for action in (UP, DOWN, RIGHT)]
    np.testing.assert_allclose([s[4]["reward_terms"].revisit for s in steps], [0.0, -2.0, -3.6], atol=1e-9)
    np.testing.assert_allclose(_split(steps[-1][0], 3)[1], [[0, 0.2, 0], [0, 1 - 0.8 ** 3, 0], [0, 0, 0]], atol=1e-6)
    vector = GridVectorEnv(1, map=_tiny(), mdp_config=config)
    vector.reset(seed=0)
    for action, (expected, *_, info) in zip((UP, DOWN, RIGHT), steps, strict=True):
        obs, _, _, _, vector_info = vector.step(np.array([action]))
        np.testing.assert_array_equal(obs[0], expected)
        assert float(vector_info["reward_terms"].revisit[0]) == info["reward_terms"].revisit
    for decay, kind in ((0.0, "memory"), (1.0, "memory"), (0.9, "local")):
        with pytest.raises(ValueError, match="visit_decay"):
            MDPConfig(observation=kind, visit_decay=decay)
