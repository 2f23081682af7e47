"""The fault-injection suite, part two: whole `agv` commands in real subprocesses, stopped by SIGINT, SIGTERM or
SIGKILL at a (seeded) random moment of their work, each with --record, and then checked against the invariants
every command keeps (docs/reference/errors.md):

- the exit status is 130 (SIGINT) or 143 (SIGTERM), or the process died of SIGKILL;
- at most one line on stderr, never a traceback;
- every file under its final name is whole: an MCAP log has its summary section, a video plays, JSON reports and
  policies are only there when the run finished;
- a log cut by SIGKILL salvages to within one episode (the fleet: within a few simulated seconds);
- a training run stopped by a signal has checkpointed its episodes, and ``--resume`` continues it exactly.

The longer version, with many trials and a full disk, is ``python scripts/bench/faults.py``.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agv_mujoco.recording.inspection import check, tally
from agv_mujoco.runs.training import read_metrics

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "policies" / "bper-paper10.pt"

pytestmark = pytest.mark.slow


def spawn(*argv: str) -> subprocess.Popen:
    """``agv ARGV`` as a user's shell starts it in the foreground (SIGINT not ignored, whatever we inherited)."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.Popen([sys.executable, "-m", "agv_mujoco", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def stop_when(process: subprocess.Popen, ready, sig: int, rng: random.Random, timeout: float = 180.0,
              spread: float = 0.5) -> tuple[int, str]:
    """Send `sig` a random moment (0 to `spread` s) after `ready()` first holds: (exit status, stderr)."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the run never reached the point where it is stopped"
        time.sleep(0.05)
    time.sleep(rng.uniform(0.0, spread))
    process.send_signal(sig)
    _, err = process.communicate(timeout=120)
    return process.returncode, err


def assert_stopped_cleanly(code: int, err: str, sig: int) -> str:
    assert code == 128 + sig, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert f"interrupted by {signal.Signals(sig).name}" in lines[0], lines[0]
    return lines[0]


def complete_episodes(log: Path) -> list[int]:
    try:
        return sorted(e["episode"] for e in tally(log).episodes)
    except (OSError, ValueError):  # not yet a readable header
        return []


def assert_whole_log(log: Path) -> None:
    report = check(log)
    assert report.problems == [], report.problems
    assert tally(log).scan.complete


def no_partials(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".") and "partial" in p.name]


def video_frames(path: Path) -> int:
    import imageio.v3 as iio

    return sum(1 for _ in iio.imiter(path))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_train_stopped_by_a_signal_checkpoints_its_episodes_and_resumes_exactly(sig, tmp_path):
    from agv_mujoco.agents.policy import read_checkpoint
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.runs.training import TrainConfig, train

    rng = random.Random(sig)
    episodes, out, log = 40, tmp_path / "run", tmp_path / "train.mcap"
    argv = ["train", "--episodes", str(episodes), "--checkpoint-every", "50", "--set", "mdp.max_steps=60", "--out",
            str(out), "--no-progress"]
    wanted = rng.randint(2, 12)
    code, err = stop_when(spawn(*argv, "--record", str(log)), lambda: (out / "metrics.csv").exists() and len(
        read_metrics(out / "metrics.csv")) >= wanted, sig, rng)
    line = assert_stopped_cleanly(code, err, sig)
    rows = read_metrics(out / "metrics.csv")
    saved = read_checkpoint(out / "state.pt")["learner_state"]["episode"]
    assert saved == len(rows) >= wanted and f"holds episode {saved} of {episodes}" in line  # no checkpoint was due
    assert complete_episodes(log) == list(range(saved)) and not (out / "policy.pt").exists()
    assert_whole_log(log)

    resumed = spawn("train", "--episodes", str(episodes), "--out", str(out), "--resume", "--no-progress")
    assert resumed.wait(300) == 0, resumed.communicate()
    reference = tmp_path / "reference" / "run"
    train(TrainConfig(episodes=episodes, checkpoint_every=50, mdp=MDPConfig(max_steps=60), out=str(reference)),
          progress=False, tensorboard=False)
    assert (out / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()
    weights = [read_checkpoint(folder / "policy.pt")["state_dict"] for folder in (out, reference)]
    assert all(weights[0][name].equal(weights[1][name]) for name in weights[1])


@pytest.mark.mujoco
@pytest.mark.parametrize("command, sig", [("eval", signal.SIGTERM), ("transfer", signal.SIGINT)])
def test_physical_episodes_stopped_by_a_signal_leave_a_whole_log_and_no_report(command, sig, tmp_path):
    rng = random.Random(len(command))
    log, report = tmp_path / "run.mcap", tmp_path / "report.json"
    world = ["--world", "mujoco"] if command == "eval" else []
    process = spawn(command, "--policy", str(SHIPPED), *world, "--tasks", "200", "--task", "random", "--max-steps"
                    if command == "transfer" else "--seed", "20" if command == "transfer" else "0", "--record",
                    str(log), "--json", str(report), "--no-progress")
    code, err = stop_when(process, lambda: len(complete_episodes(log)) >= 1, sig, rng)
    assert_stopped_cleanly(code, err, sig)
    assert not report.exists()
    assert_whole_log(log)
    episodes = complete_episodes(log)
    assert episodes == list(range(len(episodes))) and episodes
    no_partials(tmp_path)


@pytest.mark.mujoco
def test_render_stopped_by_a_signal_keeps_the_frames_so_far_as_a_whole_video(tmp_path):
    rng = random.Random(3)
    video, log = tmp_path / "drive.mp4", tmp_path / "drive.mcap"
    partial = tmp_path / ".drive.mp4.partial.mp4"
    process = spawn("render", "--policy", "optimal", "--map", "paper-30", "--size", "160x120", "--out", str(video),
                    "--record", str(log), "--no-progress")
    code, err = stop_when(process, lambda: partial.exists() and partial.stat().st_size > 0, signal.SIGTERM, rng)
    assert_stopped_cleanly(code, err, signal.SIGTERM)
    assert video_frames(video) > 0
    assert_whole_log(log)
    no_partials(tmp_path)


@pytest.mark.mujoco
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_the_fleet_stopped_by_a_signal_keeps_its_log_and_video(sig, tmp_path):
    """SIGINT and SIGTERM close both files; SIGKILL leaves a log that salvages to within a few simulated seconds
    (the chunk is closed at least every `FLUSH_EVERY_S`)."""
    from agv_mujoco.fleet.views import FLUSH_EVERY_S

    rng = random.Random(sig)
    log, video = tmp_path / "fleet.mcap", tmp_path / "fleet.mp4"
    process = spawn("fleet", "--world", "mujoco", "--agvs", "4", "--steps", "200", "--record", str(log), "--video",
                    str(video))

    partial = tmp_path / ".fleet.mp4.partial.mp4"

    def far_enough() -> bool:  # both files are being written: the physical run is under way
        return partial.exists() and partial.stat().st_size > 0 and _covered_seconds(log) > 1.0

    if sig == signal.SIGKILL:
        seen = {}

        def ready() -> bool:  # the log time the file holds just before the kill
            if not far_enough():
                return False
            seen["end"] = _covered_seconds(log)
            return seen["end"] > 3 * FLUSH_EVERY_S

        stop_when(process, ready, sig, rng, spread=0.0)
        assert process.returncode == -signal.SIGKILL
        saved = tmp_path / "saved.mcap"
        from agv_mujoco.cli import main

        assert main(["inspect", str(log), "--salvage", str(saved)]) == 0
        assert _covered_seconds(saved) >= seen["end"] - 0.5  # everything flushed before the kill is recovered
        assert_whole_log(saved)
        assert not video.exists()  # an unfinished video never takes the user's name
        return
    code, err = stop_when(process, far_enough, sig, rng)
    assert_stopped_cleanly(code, err, sig)
    assert_whole_log(log)
    assert video_frames(video) > 0
    no_partials(tmp_path)


def _covered_seconds(log: Path) -> float:
    """Seconds of log time between the log's first and last /tf message (each AGV's pose), readable so far."""
    try:
        result = tally(log)
    except (OSError, ValueError):
        return 0.0
    if result.start_ns is None:
        return 0.0
    return (result.end_ns - result.start_ns) / 1e9


SWEEP_CHILD = """
import sys
from pathlib import Path
from agv_mujoco.cli import run_script
from agv_mujoco.experiments.sweeps import plan, run_local

def main():
    run_local(plan(maps=("paper-10",), seeds=2, episodes=100, tasks=5), Path(sys.argv[1]), workers=2)

if __name__ == "__main__":
    raise SystemExit(run_script(main))
"""


def test_a_local_sweep_stopped_by_sigterm_stops_its_workers_checkpointed(tmp_path):
    """The sweep's process hands the signal to its worker processes, which checkpoint their runs and leave; none is
    left running, and every run holds a state.pt to resume from."""
    from agv_mujoco.agents.policy import read_checkpoint

    child, root = tmp_path / "sweep.py", tmp_path / "sweep"
    child.write_text(SWEEP_CHILD)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    process = subprocess.Popen([sys.executable, str(child), str(root)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env, cwd=ROOT)
    rows = lambda: sum(len(f.read_text().splitlines()) - 1 for f in root.rglob("metrics.csv"))  # noqa: E731
    workers: set[int] = set()

    def ready() -> bool:
        workers.update(_children(process.pid))
        return root.exists() and rows() >= 20

    code, err = stop_when(process, ready, signal.SIGTERM, random.Random(5))
    assert code == 143 and err.strip() == "sweep.py: interrupted by SIGTERM", err
    deadline = time.monotonic() + 10  # multiprocessing's resource tracker leaves once it sees the sweep gone
    while [pid for pid in workers if Path(f"/proc/{pid}").exists()] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(workers) >= 2 and not [pid for pid in workers if Path(f"/proc/{pid}").exists()]
    states = list(root.rglob("state.pt"))
    assert states and all(read_checkpoint(s)["learner_state"]["episode"] >= 0 for s in states)


def _children(pid: int) -> set[int]:
    """The processes whose parent is `pid` (read from /proc)."""
    found = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.add(int(stat.parent.name))
    return found
