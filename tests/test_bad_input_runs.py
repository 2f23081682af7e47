"""The bad-input suite, part two: runs that go wrong while they work.  A NaN loss, a second process on the same run
folder, a stale lock, a log without a summary section, help that explains every flag, and SIGKILLs at random points
of train / eval / render / transfer with --record (real subprocesses), after which every complete episode is
recoverable, nothing is half-written under its final name, and a resumed run is exact with TensorBoard holding each
episode once."""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import one_line
from cli_helpers import run_cli as run

from agv_mujoco.agents.policy import read_checkpoint
from agv_mujoco.cli import build_parser, main
from agv_mujoco.core.run_lock import LOCK_NAME
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.recording.inspection import tally
from agv_mujoco.runs.training import TrainConfig, read_metrics, train

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "policies" / "bper-paper10.pt"




# ---- training that goes wrong


def test_a_nan_loss_stops_the_run_and_keeps_the_last_good_checkpoint(tmp_path, capsys):
    """lr=1e12 overflows the network within a few updates; updates start only after 700 transitions, so the
    checkpoints of the first (random-walk) episodes are written before it diverges."""
    out = tmp_path / "run"
    code, _, err = run(capsys, ["train", "--episodes", "20", "--set", "learner.lr=1e12", "learner.learning_starts=700",
                                "--checkpoint-every", "1", "--out", str(out), "--no-progress"])
    line = one_line(err)
    assert code == 2 and "training diverged: the loss is" in line and "is kept" in line, line
    assert "Warning" not in err  # NumPy's overflow warnings do not reach the terminal
    state = read_checkpoint(out / "state.pt")["learner_state"]
    assert f"(episode {state['episode']})" in line
    assert len(read_metrics(out / "metrics.csv")) == state["episode"]  # no row of the diverged episode
    assert not (out / "policy.pt").exists() and not (out / LOCK_NAME).exists()


def test_a_second_process_on_the_same_out_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).write_text("1\n")  # pid 1 is alive: another process holds the folder
    code, _, err = run(capsys, ["train", "--episodes", "1", "--out", str(out), "--force", "--no-progress"])
    assert code == 2 and "is in use by another agv process (pid 1)" in one_line(err)
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]


def test_a_stale_lock_of_a_killed_run_is_taken_over(tmp_path, capsys):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{dead.pid}\n")
    code, _, _ = run(capsys, ["train", "--episodes", "1", "--out", str(out), "--no-progress", "--force"])
    assert code == 0 and (out / "policy.pt").exists() and not (out / LOCK_NAME).exists()


def test_force_replaces_a_run_and_resume_extends_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert run(capsys, ["train", "--episodes", "2", "--out", str(out), "--no-progress"])[0] == 0
    (out / "notes.txt").write_text("mine\n")
    assert run(capsys, ["train", "--episodes", "1", "--out", str(out), "--force", "--no-progress"])[0] == 0
    assert len(read_metrics(out / "metrics.csv")) == 1 and (out / "notes.txt").read_text() == "mine\n"
    assert run(capsys, ["train", "--episodes", "3", "--out", str(out), "--resume", "--no-progress"])[0] == 0
    assert [r["episode"] for r in read_metrics(out / "metrics.csv")] == [0, 1, 2]


@pytest.fixture
def immutable_dir(tmp_path):
    """A folder even root cannot write in (`chattr +i`); skipped where the file system or the sandbox refuses."""
    folder = tmp_path / "immutable"
    folder.mkdir()
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False).returncode != 0:
        pytest.skip("chattr +i is not available here")
    try:
        yield folder
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=False)


@pytest.mark.parametrize("argv, flag", [
    (["eval", "--policy", str(SHIPPED), "--json", "IMM/r.json"], "--json"),
    (["train", "--out", "IMM/run"], "--out"),
    (["render", "--policy", "optimal", "--out", "IMM/v.mp4"], "--out"),
    (["inspect", "LOG", "--csv", "IMM/s.csv"], "--csv"),
])
def test_an_unwritable_folder_is_refused_before_any_work(argv, flag, immutable_dir, tmp_path, capsys):
    log = tmp_path / "e.mcap"
    if "LOG" in argv:
        assert main(["eval", "--policy", str(SHIPPED), "--tasks", "1", "--record", str(log), "--no-progress"]) == 0
        capsys.readouterr()
    argv = [a.replace("IMM", str(immutable_dir)).replace("LOG", str(log)) for a in argv]
    code, _, err = run(capsys, argv)
    line = one_line(err)
    assert code == 2 and line.startswith(f"agv {argv[0]}: {flag} ") and "Operation not permitted" in line, line
    assert list(immutable_dir.iterdir()) == []


# ---- logs and help


def test_check_accepts_a_valid_log_without_a_summary_section(tmp_path, capsys):
    from mcap.reader import make_reader
    from mcap.writer import IndexType, Writer

    log = tmp_path / "eval.mcap"
    code, _, _ = run(capsys, ["eval", "--policy", str(SHIPPED), "--tasks", "2", "--record", str(log), "--no-progress"])
    assert code == 0
    bare = tmp_path / "bare.mcap"
    with log.open("rb") as src, bare.open("wb") as dst:
        writer = Writer(dst, index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
                        use_statistics=False, use_summary_offsets=False)
        writer.start()
        schemas, channels = {}, {}
        for schema, channel, message in make_reader(src).iter_messages():
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                               schemas.get(channel.schema_id, 0), channel.metadata)
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    with bare.open("rb") as fh:
        assert make_reader(fh).get_summary() is None
    code, out, err = run(capsys, ["inspect", str(bare), "--check"])
    assert code == 0 and err == "" and "no summary section" in out and f"{bare}: ok" in out


def _parsers():
    parser = build_parser()
    yield "agv", parser
    for name, sub in parser._subparsers._group_actions[0].choices.items():
        yield f"agv {name}", sub
        for action in sub._actions:
            if isinstance(action, type(parser._subparsers._group_actions[0])):
                for child, grandchild in action.choices.items():
                    yield f"agv {name} {child}", grandchild


@pytest.mark.parametrize("name, parser", list(_parsers()), ids=[n for n, _ in _parsers()])
def test_help_explains_every_flag_and_ends_with_examples(name, parser):
    for action in parser._actions:
        if action.option_strings and action.dest != "help":
            assert action.help, f"{name} {action.option_strings[0]} has no help"
            if action.nargs != 0 and action.default is not None and action.default != []:
                assert "default" in parser.formatter_class("x")._get_help_string(action), (name, action.dest)
    text = parser.format_help()
    tail = text.rstrip().splitlines()
    examples = tail[tail.index("examples:") + 1:]
    assert 2 <= len(examples) <= 3 and all(line.strip().startswith(("agv ", "for ", "python ")) for line in examples)


@pytest.mark.parametrize("backend", ["bogus", "glx"])
def test_a_machine_that_cannot_render_is_told_before_any_work(backend, tmp_path):
    """MUJOCO_GL picks MuJoCo's GL backend when it is imported, so this needs a fresh process: an unknown name, and
    glx without a display (the usual mistake on a headless server)."""
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"} | {"MUJOCO_GL": backend}
    video, log = tmp_path / "v.mp4", tmp_path / "v.mcap"
    done = subprocess.run([sys.executable, "-m", "agv_mujoco", "render", "--policy", "optimal", "--size", "64x48",
                           "--out", str(video), "--record", str(log), "--no-progress"], capture_output=True,
                          text=True, env=env, cwd=ROOT, check=False)
    if done.returncode == 0:
        pytest.skip(f"MUJOCO_GL={backend} renders on this machine")
    line = one_line(done.stderr)
    assert done.returncode == 2 and line.startswith("agv render: ") and "MUJOCO_GL" in line, line
    assert list(tmp_path.iterdir()) == []


# ---- kills at random points


def spawn(*argv: str) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.Popen([sys.executable, "-m", "agv_mujoco", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)


def kill_when(process: subprocess.Popen, ready, rng: random.Random, timeout: float = 120.0) -> None:
    """SIGKILL `process` a random moment (0-0.3 s) after `ready()` first holds."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the run never reached the kill point"
        time.sleep(0.05)
    time.sleep(rng.uniform(0.0, 0.3))
    process.send_signal(signal.SIGKILL)
    process.wait(30)
    assert process.returncode == -signal.SIGKILL, "finished before the kill: the kill point is too late"


def complete_episodes(log: Path) -> list[int]:
    try:
        return sorted(e["episode"] for e in tally(log).episodes)
    except (OSError, ValueError):  # not yet a readable header
        return []


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.slow
def test_train_killed_at_a_random_point_loses_nothing_and_resumes_exactly(tmp_path, capsys):
    rng = random.Random(os.getpid())
    episodes, out, log = 30, tmp_path / "run", tmp_path / "train.mcap"
    kill_after = rng.randint(4, 10)  # leaves 20+ short episodes (~1 s or more) for the random delay to land in
    argv = ["train", "--episodes", str(episodes), "--checkpoint-every", "4", "--set", "mdp.max_steps=60", "--out",
            str(out), "--no-progress"]
    first = spawn(*argv, "--record", str(log))
    kill_when(first, lambda: (out / "metrics.csv").exists() and len(read_metrics(out / "metrics.csv")) >= kill_after,
              rng)
    rows = read_metrics(out / "metrics.csv")
    logged = complete_episodes(log)
    assert [r["episode"] for r in rows] == list(range(len(rows)))
    assert logged == list(range(len(logged))) and abs(len(logged) - len(rows)) <= 1  # within the episode in flight
    saved = read_checkpoint(out / "state.pt")["learner_state"]["episode"]  # whole: written atomically
    assert saved % 4 == 0 and saved <= len(rows)

    # a new run on the killed run's folder is refused: it would overwrite what the kill left
    code, _, err = run(capsys, ["train", "--episodes", str(episodes), "--out", str(out), "--no-progress"])
    assert code == 2 and "already holds a run" in one_line(err)

    old_log = digest(log)
    second = spawn(*argv, "--resume", "--record", str(log))
    stdout, stderr = second.communicate(timeout=300)
    assert second.returncode == 0, stderr
    assert digest(log) == old_log and "resume1" in stdout
    resumed = complete_episodes(tmp_path / "train.resume1.mcap")
    assert resumed == list(range(saved, episodes))
    assert [r["episode"] for r in read_metrics(out / "metrics.csv")] == list(range(episodes))

    reference = tmp_path / "reference"
    train(TrainConfig(episodes=episodes, checkpoint_every=4, mdp=MDPConfig(max_steps=60), out=str(reference)),
          progress=False, tensorboard=False)
    assert (out / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()
    weights = [read_checkpoint(folder / "policy.pt")["state_dict"] for folder in (out, reference)]
    assert all(weights[0][name].equal(weights[1][name]) for name in weights[1])

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(out / "tb"))
    events.Reload()
    assert [e.step for e in events.Scalars("train/return")] == list(range(episodes))  # each episode once


def test_eval_killed_at_a_random_point_leaves_no_report_and_every_complete_episode(tmp_path, capsys):
    rng = random.Random(os.getpid() + 1)
    log, report = tmp_path / "eval.mcap", tmp_path / "eval.json"
    process = spawn("eval", "--policy", str(SHIPPED), "--tasks", "5000", "--task", "random", "--map", "random:10x10",
                    "--record", str(log), "--json", str(report), "--no-progress")
    wanted = rng.randint(2, 20)
    kill_when(process, lambda: len(complete_episodes(log)) >= wanted, rng)
    assert not report.exists() and not list(tmp_path.glob(".*partial*"))
    episodes = complete_episodes(log)
    assert len(episodes) >= wanted and episodes == list(range(len(episodes)))
    code, out, _ = run(capsys, ["inspect", str(log), "--check"])
    assert code == 1 and "truncated" in out
    fixed = tmp_path / "fixed.mcap"
    assert run(capsys, ["inspect", str(log), "--salvage", str(fixed)])[0] == 0
    assert complete_episodes(fixed) == episodes
    assert run(capsys, ["inspect", str(fixed), "--check"])[0] == 0


def test_render_killed_at_a_random_point_leaves_no_half_video(tmp_path, capsys):
    rng = random.Random(os.getpid() + 2)
    video, log = tmp_path / "drive.mp4", tmp_path / "drive.mcap"
    process = spawn("render", "--policy", "optimal", "--map", "paper-30", "--size", "160x120", "--out", str(video),
                    "--record", str(log), "--no-progress")
    partial = tmp_path / ".drive.mp4.partial.mp4"
    kill_when(process, lambda: partial.exists() and partial.stat().st_size > 0, rng)
    assert not video.exists()  # the frames so far are in the hidden partial file, never under the user's name
    code, out, _ = run(capsys, ["inspect", str(log)])
    assert code == 0 and ("TRUNCATED" in out or "complete" in out)


def test_transfer_killed_at_a_random_point_leaves_no_report(tmp_path, capsys):
    rng = random.Random(os.getpid() + 3)
    log, report = tmp_path / "t.mcap", tmp_path / "t.json"
    process = spawn("transfer", "--policy", str(SHIPPED), "--tasks", "200", "--max-steps", "20", "--record", str(log),
                    "--json", str(report), "--no-progress")
    wanted = rng.randint(2, 4)  # grid and physical episodes alternate in the log
    kill_when(process, lambda: len(complete_episodes(log)) >= wanted, rng, timeout=180)
    assert not report.exists()
    episodes = complete_episodes(log)
    assert len(episodes) >= wanted and episodes == list(range(len(episodes)))
    code, out, _ = run(capsys, ["inspect", str(log)])
    assert code == 0 and f"episodes: {len(episodes)}" in out


def test_a_write_that_fails_halfway_leaves_the_old_file_and_no_temporary(tmp_path):
    from agv_mujoco.core.atomic import FILE_MODE, atomic_write

    target = tmp_path / "policy.pt"
    target.write_bytes(b"the good policy")
    with pytest.raises(RuntimeError), atomic_write(target, "wb") as fh:
        fh.write(b"half of a new one")
        raise RuntimeError("disk full, say")
    assert target.read_bytes() == b"the good policy" and sorted(p.name for p in tmp_path.iterdir()) == ["policy.pt"]
    with atomic_write(target, "wb") as fh:
        fh.write(b"the new policy")
    assert target.read_bytes() == b"the new policy" and target.stat().st_mode & 0o777 == FILE_MODE  # not mkstemp's 0600


def test_reports_are_valid_json_written_whole(tmp_path, capsys):
    report = tmp_path / "sub" / "eval.json"
    code, _, _ = run(capsys, ["eval", "--policy", str(SHIPPED), "--tasks", "3", "--json", str(report), "--no-progress"])
    assert code == 0
    assert json.loads(report.read_text())["tasks"] == 3
    assert sorted(p.name for p in report.parent.iterdir()) == ["eval.json"]
