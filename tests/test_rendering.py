"""Frames and videos: a frame shows the warehouse, a video decodes with the frames written, the CLI writes one."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from agv_mujoco.cli import main
from agv_mujoco.maps.layout import Layout
from agv_mujoco.runs.rendering import END_HOLD_S, Trail, render_episode

pytestmark = pytest.mark.mujoco

TINY = Layout.from_text("S#\n.G\n", name="tiny")
"""Two moves of the optimal planner (down, right): a video of a few simulated seconds."""


def test_env_rgb_array_frame_is_not_blank():
    from agv_mujoco.envs.agv_env import AGVEnv

    env = AGVEnv(TINY, world="mujoco", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 50


@pytest.mark.parametrize("camera", ["top", "chase"])
def test_video_decodes_with_the_expected_frame_count(tmp_path, camera):
    fps = 10
    video = render_episode("optimal", TINY, tmp_path / "run.mp4", camera, fps, width=160, height=120,
                           progress=False)
    assert video.success and video.steps == video.optimal_length == 2 and video.contacts == 0
    # One frame at the start, one per 1/fps of simulated time, then the final frame held.
    expected = 1 + int(video.sim_time * fps + 1e-6) + round(END_HOLD_S * fps)
    assert video.frames == expected
    frames = iio.imread(video.path, index=None)
    assert frames.shape == (video.frames, 120, 160, 3)
    assert frames[0].std() > 10


def test_trail_keeps_one_point_per_straight_run():
    trail = Trail()
    for x in np.linspace(0.5, 2.5, 50):
        trail.add(float(x), 0.5)
    for y in np.linspace(0.5, 1.5, 30):
        trail.add(2.5, float(y))
    assert trail.points == [(0.5, 0.5), (2.5, 0.5), (2.5, 1.5)]


def test_render_cli_writes_a_video(tmp_path, capsys):
    map_file = tmp_path / "m.txt"
    TINY.save(map_file)
    out = tmp_path / "cli.mp4"
    assert main(["render", "--policy", "optimal", "--map", str(map_file), "--out", str(out), "--camera", "top",
                 "--fps", "5", "--size", "160x120", "--no-progress"]) == 0
    assert "reached the goal in 2 moves" in capsys.readouterr().out
    assert iio.imread(out, index=None).shape[1:] == (120, 160, 3)


def test_render_cli_rejects_bad_values_in_one_line(capsys):
    assert main(["render", "--policy", "optimal", "--size", "big"]) == 2
    assert main(["render", "--policy", "optimal", "--map", "no-such-map"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "Traceback" not in err


class _Scripted:
    """A stand-in for a trained policy: plays a fixed list of actions, checking it is called like `Policy.act`."""

    def __init__(self, actions: list[int]) -> None:
        self.actions = list(actions)

    def act(self, obs: np.ndarray, mode: str, rng: np.random.Generator, action_mask=None) -> int:
        assert obs.shape == (6,) and mode == "softmax" and isinstance(rng, np.random.Generator)
        return self.actions.pop(0)


def test_a_policy_that_only_bumps_is_capped_and_its_video_has_no_motion(tmp_path):
    fps = 10
    video = render_episode(_Scripted([0, 2, 0]), TINY, tmp_path / "bump.mp4", "top", fps, mode="softmax",
                           max_steps=3, width=160, height=120, progress=False)
    assert not video.success and video.steps == 3 and video.blocked == 3 and video.path_length == 0
    assert video.sim_time == 0.0 and video.frames == 1 + round(END_HOLD_S * fps)


def test_marks_and_overlay_change_the_frame_where_they_are_drawn():
    from agv_mujoco.runs.rendering import Overlay
    from agv_mujoco.worlds.mujoco import MujocoWorld
    from agv_mujoco.worlds.mujoco.frames import FrameRenderer, Marks

    world = MujocoWorld()
    world.reset(TINY, TINY.start, np.random.default_rng(0))
    renderer = FrameRenderer(world.model, 160, 120)
    plain = renderer.render(world.data, "top")
    marks = Marks(planned=[TINY.centre(c) for c in [(0, 0), (1, 0), (1, 1)]], start=TINY.centre(TINY.start),
                  heading=world.controller.pose(), rays=world.rays())
    marked = renderer.render(world.data, "top", marks)
    renderer.close()
    assert len(world.rays()) == 4 and sum(r.hit for r in world.rays()) >= 2  # the wall and the shelf next door
    assert (np.abs(marked.astype(int) - plain).sum(axis=2) > 30).mean() > 0.01
    overlay = Overlay()
    overlay.step, overlay.action, overlay.sensed, overlay.reward = 3, 1, (-1, 0, -1, 1), -0.1
    assert overlay.lines()[0] == "step 3  action down  reward -0.10"
    assert overlay.lines()[1] == "sensed U:shelf D:free L:shelf R:goal"
    panel = overlay.draw(plain)[:30, :120]
    assert (panel.min(axis=2) > 150).sum() > 50 and (panel.max(axis=2) == 0).mean() > 0.5  # white text on black


def test_the_overlay_panel_follows_its_text_and_covers_only_its_corner():
    from agv_mujoco.runs.rendering import Overlay

    overlay = Overlay()
    overlay.step, overlay.action, overlay.sensed, overlay.reward = 3, 1, (-1, 0, -1, 1), -0.1
    noise = np.random.default_rng(0).integers(0, 256, (120, 320, 3), dtype=np.uint8)
    on_noise = overlay.draw(noise.copy())
    on_black = overlay.draw(np.zeros_like(noise))
    height = 5 + 11 * len(overlay.lines())
    assert np.array_equal(on_noise[:height, :231], on_black[:height, :231])  # opaque: the scene never shows through
    assert np.array_equal(on_noise[height:], noise[height:]) and np.array_equal(on_noise[:, 231:], noise[:, 231:])
    overlay.step = 4
    assert not np.array_equal(overlay.draw(np.zeros_like(noise))[:height], on_black[:height])  # not a stale panel
    narrow = overlay.draw(np.zeros((20, 100, 3), dtype=np.uint8))
    assert narrow.shape == (20, 100, 3) and narrow.max() > 200  # clipped to a small frame, still drawn


def test_a_split_frame_holds_each_camera_as_it_renders_alone():
    from agv_mujoco.worlds.mujoco import MujocoWorld
    from agv_mujoco.worlds.mujoco.frames import FrameRenderer

    world = MujocoWorld()
    world.reset(TINY, TINY.start, np.random.default_rng(0))
    limit = world.model.vis.global_.offwidth, world.model.vis.global_.offheight
    split, single = FrameRenderer(world.model, 320, 120), FrameRenderer(world.model, 160, 120)
    both = split.render_views(world.data, ("top", "chase"))
    top, chase = single.render(world.data, "top"), single.render(world.data, "chase")
    split.close()
    single.close()
    assert (world.model.vis.global_.offwidth, world.model.vis.global_.offheight) == limit
    assert both.shape == (120, 320, 3) and np.array_equal(both[:, :160], top)
    # The right viewport's rasterisation may round a few antialiased edge pixels differently.
    assert (np.abs(both[:, 160:].astype(int) - chase).max(axis=2) > 32).mean() < 0.01
    with pytest.raises(ValueError, match="offscreen limit"):
        FrameRenderer(world.model, limit[0] + 1, 120)


def test_the_world_imports_nothing_above_it():
    import subprocess
    import sys

    code = ("import sys, agv_mujoco.worlds.mujoco.world; "
            "print(sorted(m for m in sys.modules if m in ('agv_mujoco.runs.rendering', 'agv_mujoco.envs.agv_env')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_chase_cameras_line_of_sight_clears_the_racks_in_the_smallest_cell():
    import mujoco

    from agv_mujoco.worlds.mujoco.builder import agv_model_path, min_cell_size
    from agv_mujoco.worlds.mujoco.shelves import SHELF_HEIGHT

    spec = mujoco.MjSpec.from_file(str(agv_model_path()))
    behind, up = abs(spec.camera("chase").pos[1]), spec.camera("chase").pos[2]
    deck = spec.body("agv").pos[2] + spec.geom("deck").pos[2]
    # Where the sight line from the camera to the deck's centre crosses the racks' top, measured from the centre.
    offset = behind * (SHELF_HEIGHT - deck) / (up - deck)
    assert offset < min_cell_size(spec) / 2


def test_several_random_tasks_in_a_split_view_video(tmp_path):
    fps = 5
    layout = Layout.from_text("S..\n.#.\n..G\n", name="ring")
    video = render_episode("optimal", layout, tmp_path / "three.mp4", "split", fps, width=160, height=64,
                           progress=False, episodes=3, task="random", seed=4)
    assert video.episodes == 3 and video.successes == 3 and video.success
    frames = iio.imread(video.path, index=None)
    assert frames.shape == (video.frames, 64, 160, 3)
    left, right = frames[0][:, :80], frames[0][:, 80:]
    assert left.std() > 10 and right.std() > 10 and np.abs(left.astype(int) - right).mean() > 5
