"""`agv inspect` for a log user: --topics, --start/--end, --echo, --plot from the log alone, and --layout."""

from __future__ import annotations

import json

import pytest
from cli_helpers import agv as run
from recording_helpers import record_run

from agv_mujoco.recording import topics
from agv_mujoco.recording.figures import episode_table
from agv_mujoco.recording.foxglove_layout import SHIPPED, layout_for, layout_json
from agv_mujoco.recording.recorder import GRID_STEP_S


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("inspect") / "run.mcap"
    record_run(path, episodes=3, max_steps=20)
    return path


def test_echo_prints_the_selected_messages_decoded(log, capsys):
    code, out, _ = run(capsys, "inspect", str(log), "--echo", "--topics", topics.EPISODE, topics.ROOT.tf)
    lines = [json.loads(line) for line in out.splitlines()]
    assert code == 0 and {line["topic"] for line in lines} == {topics.EPISODE, topics.ROOT.tf}
    assert [line["message"]["episode"] for line in lines if line["topic"] == topics.EPISODE] == [0, 1, 2]
    tf = next(line for line in lines if line["topic"] == topics.ROOT.tf)
    assert tf["message"]["child_frame_id"] == "agv"


def test_a_time_range_keeps_only_that_stretch(log, capsys):
    # Episode 0 is 20 grid steps of GRID_STEP_S each from t = 0; the first 2 s hold its first 8 steps only.
    code, out, _ = run(capsys, "inspect", str(log), "--echo", "--topics", topics.STEP, "--end", "2")
    steps = [json.loads(line)["message"] for line in out.splitlines()]
    assert code == 0 and [s["step"] for s in steps] == list(range(1, int(2 / GRID_STEP_S) + 1))
    code, out, _ = run(capsys, "inspect", str(log), "--echo", "--topics", topics.EPISODE, "--start", "3")
    (first, *_) = [json.loads(line) for line in out.splitlines()]
    assert first["t_s"] == pytest.approx(20 * GRID_STEP_S)  # seconds from the log's start, not the selection's
    code, out, _ = run(capsys, "inspect", str(log), "--topics", topics.STEP, "--start", "2")
    assert code == 0 and f"{topics.STEP}  " in out and topics.MAP not in out


def test_csv_honours_the_selection(log, tmp_path, capsys):
    out_csv = tmp_path / "part.csv"
    code, out, _ = run(capsys, "inspect", str(log), "--csv", str(out_csv), "--end", "2")
    assert code == 0 and out.strip() == f"wrote {out_csv}: 8 steps"


def test_plot_draws_the_episode_figures_from_the_log(log, tmp_path, capsys):
    rows = episode_table(log)
    assert [r["episode"] for r in rows] == [0, 1, 2]
    assert all(r["epsilon"] == 0.5 and r["tau"] == 2.0 and r["steps"] == 20 for r in rows)
    png = tmp_path / "episodes.png"
    code, out, _ = run(capsys, "inspect", str(log), "--plot", str(png))
    assert code == 0 and out.strip() == f"wrote {png}: 3 episodes"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("argv", "message"), [
    (["--topics", "/nope"], "--topics: /nope not in"),
    (["--check", "--start", "1"], "do not apply to --check"),
    (["--start", "5", "--end", "1"], "--end 1 is before --start 5"),
    (["--start", "-1"], "must be 0 or more seconds"),
])
def test_bad_selections_are_one_line(log, capsys, argv, message):
    code, _, err = run(capsys, "inspect", str(log), *argv)
    assert code == 2 and message in err and err.count("\n") == 1


def test_the_layout_fits_the_log_and_the_shipped_one_is_current(log, tmp_path, capsys):
    assert SHIPPED.read_text() == layout_json(layout_for())  # regenerate with layout_json(layout_for())
    out = tmp_path / "layout.json"
    code, printed, _ = run(capsys, "inspect", str(log), "--layout", str(out))
    layout = json.loads(out.read_text())
    assert code == 0 and printed.startswith(f"wrote {out}")
    three_d, side = layout["content"]["items"]
    panel = three_d["content"]
    assert (layout["version"], panel["panelType"], panel["config"]["fixedFrame"]) == (1, "ThreeDee", "world")
    assert panel["config"]["topics"][topics.MAP]["colorMode"] == "rgba-fields"
    assert {topics.SCENE, topics.ROOT.path} <= set(panel["config"]["topics"])
    assert topics.ROOT.rays not in panel["config"]["topics"]  # a grid log has no rangefinder rays to show
    plotted = {p["value"] for item in side["content"]["items"] if item["content"]["panelType"] == "Plot"
               for p in item["content"]["config"]["paths"]}
    assert plotted == {"/rl/step.reward", "/rl/episode.return", "/rl/step.epsilon", "/rl/step.tau"}
    assert all(item["content"]["panelType"] != "Image" for item in side["content"]["items"])  # no camera here


@pytest.mark.parametrize("profile", ["foxglove", "ros2"])
def test_the_layout_names_only_topics_the_log_has(profile, tmp_path, capsys):
    """A grid evaluation log has no rays, no LiDAR scan, no wheel commands and no camera: its layout does not
    name them, in either profile."""
    from agv_mujoco.recording.inspection import tally

    log, out = tmp_path / "grid.mcap", tmp_path / "layout.json"
    assert run(capsys, "eval", "--policy", "policies/bper-paper10.pt", "--tasks", "1", "--record", str(log),
               "--profile", profile, "--no-progress")[0] == 0
    assert run(capsys, "inspect", str(log), "--layout", str(out))[0] == 0
    present = {stat.topic for stat in tally(log).channel_stats()}

    def strings(node):
        if isinstance(node, dict):
            yield from (item for key, value in node.items() for item in [key, *strings(value)])
        elif isinstance(node, list):
            yield from (item for value in node for item in strings(value))
        elif isinstance(node, str):
            yield node

    named = {text.split(".")[0] for text in strings(json.loads(out.read_text())) if text.startswith("/")}
    assert named and named <= present, named - present


def test_a_transfer_layout_shows_both_worlds():
    panel = json.loads(layout_json(layout_for([topics.AgvNamespace("grid"), topics.AgvNamespace("mujoco")])))
    shown = set(panel["content"]["items"][0]["content"]["config"]["topics"])
    assert {"/grid/agv/path", "/mujoco/agv/path", "/mujoco/agv/rangefinders"} <= shown
