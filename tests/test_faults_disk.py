"""The fault-injection suite, part three: every command that writes, on a real disk that fills up while it works.

The disk is a small tmpfs mounted for the test (root can; elsewhere the tests are skipped) and filled to leave a
chosen number of bytes free, so the command runs out of space at a chosen point of its work: its first write, its
log's first chunk, its report at the end.  Each case checks what a user relies on when a disk fills:

- exit status 2 and one line on stderr, "agv CMD: cannot write FILE: No space left on device", naming a file the
  command was writing; no traceback, no line from a library (the SDK, ffmpeg, TensorBoard's thread);
- no temporary file left behind, no half-written file under a final name (reports and policies are whole or absent,
  a log ends where the disk did and salvages);
- a training run continues exactly once there is space again (``--resume``, or a new run when it had no
  checkpoint yet).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from agv_mujoco.cli import main
from agv_mujoco.recording.inspection import tally

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "policies" / "bper-paper10.pt"
DISK_BYTES = 8 << 20


class Disk:
    """A tmpfs at `path`; `fill(leave)` takes all but `leave` bytes of it, `empty()` gives them back."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._filler = path / ".filler"

    def free(self) -> int:
        stats = os.statvfs(self.path)
        return stats.f_bavail * stats.f_frsize

    def fill(self, leave: int) -> None:
        with self._filler.open("ab") as fh:
            fh.write(b"\0" * max(0, self.free() - leave))

    def empty(self) -> None:
        self._filler.unlink(missing_ok=True)

    def files(self) -> list[Path]:
        return sorted(p for p in self.path.rglob("*") if p.is_file() and p != self._filler)


@pytest.fixture
def disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs", str(mount)],
                          capture_output=True, check=False)
    if done.returncode != 0:
        pytest.skip("mounting a small tmpfs needs root (CAP_SYS_ADMIN)")
    try:
        yield Disk(mount)
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("log") / "eval.mcap"
    assert main(["eval", "--policy", str(SHIPPED), "--tasks", "20", "--task", "random", "--record", str(path),
                 "--no-progress"]) == 0
    return path


def agv(capfd, argv: list[str]) -> tuple[int, str]:
    """``agv ARGV`` in this process: (exit status, everything written to file descriptor 2, libraries included)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capfd.readouterr().err


def assert_out_of_space(code: int, err: str, command: str, disk: Disk) -> Path:
    """The one-line refusal; returns the file it names."""
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    prefix = f"agv {command}: cannot write {disk.path}/"
    assert lines[0].startswith(prefix) and lines[0].endswith(": No space left on device"), lines[0]
    partials = [p.name for p in disk.files() if ".partial" in p.name]
    assert not partials, partials
    return Path(lines[0][len(f"agv {command}: cannot write "):-len(": No space left on device")])


def assert_whole_or_absent(paths: list[Path]) -> None:
    """Reports and policies are whole when present; a log is readable up to where the disk ended."""
    from agv_mujoco.agents.policy import read_checkpoint

    for path in paths:
        if not path.exists():
            continue
        if path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".pt":
            read_checkpoint(path)
        elif path.suffix == ".mcap":
            tally(path)  # the forward scan reads every intact chunk (a truncated file salvages)


WRITES = {
    "eval --json, at its only write": (0, ["eval", "--policy", str(SHIPPED), "--tasks", "3", "--json", "D/e.json"]),
    "eval --record, mid-log": (40_000, ["eval", "--policy", str(SHIPPED), "--tasks", "300", "--task", "random",
                                        "--record", "D/e.mcap", "--json", "D/e.json"]),
    "eval --record, at its metadata": (0, ["eval", "--policy", str(SHIPPED), "--tasks", "3", "--record",
                                           "D/e.mcap"]),
    "map generate --out": (0, ["map", "generate", "--size", "30x30", "--out", "D/m.txt"]),
    "map show --png": (0, ["map", "show", "paper-30", "--png", "D/m.png"]),
    "map mjcf --out and its meshes": (30_000, ["map", "mjcf", "paper-30", "--out", "D/w.xml"]),
    "export --onnx": (0, ["export", "--policy", str(SHIPPED), "--onnx", "D/q.onnx"]),
    "inspect --salvage": (0, ["inspect", "LOG", "--salvage", "D/s.mcap"]),
    "inspect --csv": (0, ["inspect", "LOG", "--csv", "D/s.csv"]),
    "inspect --plot": (0, ["inspect", "LOG", "--plot", "D/p.png"]),
    "inspect --layout": (0, ["inspect", "LOG", "--layout", "D/l.json"]),
    "fleet --json": (0, ["fleet", "--agvs", "4", "--steps", "50", "--json", "D/f.json"]),
}


@pytest.mark.parametrize("leave, argv", list(WRITES.values()), ids=list(WRITES))
def test_a_full_disk_is_one_line_naming_the_file_and_leaves_nothing_half_written(leave, argv, disk, log, capfd):
    argv = [a.replace("D/", f"{disk.path}/").replace("LOG", str(log)) for a in argv]
    disk.fill(leave)
    code, err = agv(capfd, argv)
    named = assert_out_of_space(code, err, argv[0], disk)
    assert str(named) in argv or named.parent.name.endswith("_meshes"), named  # one of its own outputs
    assert_whole_or_absent(disk.files())


@pytest.mark.slow
@pytest.mark.mujoco
@pytest.mark.parametrize("leave, argv", [
    (60_000, ["render", "--policy", "optimal", "--size", "160x120", "--out", "D/v.mp4", "--record", "D/v.mcap"]),
    (30_000, ["transfer", "--policy", str(SHIPPED), "--tasks", "20", "--max-steps", "20", "--record", "D/t.mcap",
              "--json", "D/t.json"]),
    (300_000, ["fleet", "--world", "mujoco", "--agvs", "3", "--steps", "60", "--record", "D/f.mcap", "--video",
               "D/f.mp4", "--json", "D/f.json"]),
], ids=["render", "transfer", "fleet --world mujoco"])
def test_physical_commands_on_a_full_disk(leave, argv, disk, capfd):
    argv = [a.replace("D/", f"{disk.path}/") for a in argv]
    disk.fill(leave)
    code, err = agv(capfd, argv)
    assert_out_of_space(code, err, argv[0], disk)
    assert_whole_or_absent(disk.files())
    assert not [p for p in disk.files() if p.suffix == ".mp4"]  # a video that could not be finished is not kept


@pytest.mark.slow
@pytest.mark.parametrize("leave", [0, 20_000, 400_000], ids=["first write", "first checkpoint", "mid-run"])
def test_training_on_a_full_disk_stops_in_one_line_and_continues_exactly_once_there_is_space(leave, disk, tmp_path,
                                                                                             capfd):
    from agv_mujoco.agents.policy import read_checkpoint
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.runs.training import TrainConfig, train

    out, log = disk.path / "run", disk.path / "train.mcap"
    flags = ["--episodes", "30", "--checkpoint-every", "5", "--set", "mdp.max_steps=60", "--no-progress"]
    disk.fill(leave)
    code, err = agv(capfd, ["train", "--out", str(out), "--record", str(log), *flags])
    assert_out_of_space(code, err, "train", disk)
    assert_whole_or_absent(disk.files())
    disk.empty()
    resume = (out / "state.pt").exists()
    code, err = agv(capfd, ["train", "--out", str(out), *(["--resume"] if resume else []), *flags])
    assert code == 0, err
    reference = tmp_path / "reference"
    train(TrainConfig(episodes=30, checkpoint_every=5, mdp=MDPConfig(max_steps=60), out=str(reference)), progress=False,
          tensorboard=False)
    assert (out / "metrics.csv").read_bytes() == (reference / "metrics.csv").read_bytes()
    weights = [read_checkpoint(folder / "policy.pt")["state_dict"] for folder in (out, reference)]
    assert all(weights[0][name].equal(weights[1][name]) for name in weights[1])


@pytest.mark.slow
def test_a_resume_with_little_space_keeps_the_checkpoint_and_continues_once_there_is_space(disk, tmp_path, capfd):
    from agv_mujoco.agents.policy import read_checkpoint

    flags = ["--checkpoint-every", "5", "--set", "mdp.max_steps=60", "--no-progress"]
    first = tmp_path / "run"
    assert agv(capfd, ["train", "--out", str(first), "--episodes", "10", *flags])[0] == 0
    out = disk.path / "run"
    shutil.copytree(first, out)
    before = (out / "state.pt").read_bytes()
    disk.fill(50_000)  # the next state.pt (~400 kB) does not fit
    code, err = agv(capfd, ["train", "--out", str(out), "--resume", "--episodes", "30", *flags])
    assert_out_of_space(code, err, "train", disk)
    assert (out / "state.pt").read_bytes() == before or read_checkpoint(out / "state.pt")
    disk.empty()
    assert agv(capfd, ["train", "--out", str(out), "--resume", "--episodes", "30", *flags])[0] == 0
    assert agv(capfd, ["train", "--out", str(tmp_path / "reference"), "--episodes", "30", *flags])[0] == 0
    assert (out / "metrics.csv").read_bytes() == (tmp_path / "reference" / "metrics.csv").read_bytes()
