"""The long fault-injection suite: every long `agv` command stopped by SIGINT, SIGTERM and SIGKILL at random moments,
and on a disk that fills up or turns read-only while it writes, each case checked against the invariants of
docs/reference/errors.md; then the two figures of that page.

Cases (each a real `agv` process; the moment of each signal is drawn from ``--seed``):

* signals: ``train``, ``eval --world mujoco``, ``transfer``, ``render`` and ``fleet --world mujoco``, each with
  ``--record`` (and its report, video), stopped by SIGINT, SIGTERM or SIGKILL a random moment after its work has
  started; afterwards the exit status is 130/143 or death by SIGKILL, stderr holds at most one line and no traceback,
  every file under its final name is whole (a log has its summary section, a video plays, a report or policy is
  complete), a killed log salvages to within one episode (the fleet's: within 5 s of simulated time, measured
  against the simulated time at the kill), and a stopped training run resumes to the same files as an
  uninterrupted one;
* disk: the same commands and the file writers (``map``, ``export``) on a small tmpfs filled to leave a few bytes
  free, or mounted read-only (root only; skipped elsewhere): exit 2, one line naming the file, no temporary left,
  nothing half-written under a final name.  (Linux refuses to remount a file system read-only while a file on it is
  open for writing, so a disk that turns read-only mid-write is the in-process shim's case, tests/test_faults.py.)
* figure 1: ``agv fleet --world mujoco --record`` SIGKILLed at a random moment of its simulated run: the share of
  the simulated time before the kill that the salvaged log covers (the child reports its simulated clock through a
  pipe, so the moment of death is known to a control tick);
* figure 2: ``agv train`` SIGINTed at a random episode, then ``--resume``: metrics.csv and policy.pt against the
  uninterrupted run's, byte for byte.

    python scripts/bench/faults.py [--trials 2] [--figure-trials 20] [--seed 0] [--json faults.json]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, examples, non_negative_int, positive_int

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "bper-paper10.pt"
TRAIN_FLAGS = ["--episodes", "40", "--checkpoint-every", "50", "--set", "mdp.max_steps=60", "--no-progress"]
"""The training run every train case uses: no periodic checkpoint, so each resume starts from the one the signal
made (or from episode 0)."""
FLEET = ["fleet", "--world", "mujoco", "--agvs", "4", "--steps", "150"]
SIM_CLOCK_CHILD = """
import os, struct, sys
import agv_mujoco.fleet.physics as physics
fd, tick = int(sys.argv[1]), physics.MujocoFleet.tick
def reporting_tick(self):
    done = tick(self)
    os.write(fd, struct.pack("d", self.time))
    return done
physics.MujocoFleet.tick = reporting_tick
from agv_mujoco.cli import main
raise SystemExit(main(sys.argv[2:]))
"""
"""`agv ARGV` with the fleet's simulated clock written to a pipe after every control tick."""


@dataclass
class Case:
    section: str
    name: str
    held: bool
    detail: str = ""


@dataclass
class Suite:
    cases: list[Case] = field(default_factory=list)

    def add(self, section: str, name: str, check: Callable[[], str | None]) -> None:
        """Run `check`: None or "" when every invariant held, else what broke."""
        try:
            problem = check()
        except AssertionError as exc:
            problem = f"assertion: {exc}"[:300]
        except Exception as exc:  # noqa: BLE001 - a case that crashes the harness is a case that did not hold
            problem = f"{type(exc).__name__}: {exc}"[:300]
        self.cases.append(Case(section, name, not problem, problem or ""))
        print(f"{'ok  ' if not problem else 'FAIL'} {section:8} {name}{'' if not problem else ': ' + problem}",
              flush=True)


def spawn(argv: list[str], *, clock: bool = False, cwd: Path = ROOT) -> tuple[subprocess.Popen, int | None]:
    """`agv ARGV` as a shell starts it in the foreground; with `clock`, also the read end of its sim-clock pipe."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    if not clock:
        return subprocess.Popen([sys.executable, "-m", "agv_mujoco", *argv], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env, cwd=cwd,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)), None
    read, write = os.pipe()
    process = subprocess.Popen([sys.executable, "-c", SIM_CLOCK_CHILD, str(write), *argv], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env, cwd=cwd, pass_fds=(write,),
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(write)
    return process, read


class SimClock:
    """The latest simulated time a `spawn(clock=True)` child reported, read by a thread until the pipe closes."""

    def __init__(self, fd: int) -> None:
        self.time = 0.0
        self._thread = threading.Thread(target=self._read, args=(fd,), daemon=True)
        self._thread.start()

    def _read(self, fd: int) -> None:
        with os.fdopen(fd, "rb", buffering=0) as pipe:
            pending = b""
            while chunk := pipe.read(4096):
                pending += chunk
                whole = len(pending) // 8 * 8
                if whole:
                    self.time = struct.unpack("d", pending[whole - 8:whole])[0]
                    pending = pending[whole:]

    def final(self) -> float:
        self._thread.join(30)
        return self.time


def wait_for(process: subprocess.Popen, ready: Callable[[], bool], timeout: float = 300.0) -> bool:
    """Poll `ready` until it holds (True) or the process ends first (False)."""
    deadline = time.monotonic() + timeout
    while not ready():
        if process.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def stop(process: subprocess.Popen, sig: int) -> tuple[int, str]:
    if process.poll() is None:
        process.send_signal(sig)
    _, err = process.communicate(timeout=300)
    return process.returncode, err


def one_line(err: str) -> str | None:
    lines = err.strip().splitlines()
    if "Traceback" in err or len(lines) > 1:
        return f"stderr: {err.strip()[:300]!r}"
    return None


def exit_problem(code: int, sig: int) -> str | None:
    if code == 0:
        return None  # it finished before the signal: then every file must simply be whole
    expected = -signal.SIGKILL if sig == signal.SIGKILL else 128 + sig
    return None if code == expected else f"exit status {code}, expected {expected}"


def log_problem(log: Path, killed: bool) -> str | None:
    from agv_mujoco.recording.inspection import check
    from agv_mujoco.recording.salvage import salvage

    if not log.exists():
        return None if killed else f"{log.name} missing"
    if not killed:
        report = check(log)
        return "; ".join(report.problems) or None
    saved = log.with_name(f"{log.stem}.saved.mcap")
    salvage(log, saved)
    report = check(saved)
    return "; ".join(report.problems) or None


def complete_episodes(log: Path) -> list[int]:
    from agv_mujoco.recording.inspection import tally

    try:
        return sorted(e["episode"] for e in tally(log).episodes)
    except (OSError, ValueError):
        return []


def covered_seconds(log: Path) -> float:
    from agv_mujoco.recording.inspection import tally

    try:
        result = tally(log)
    except (OSError, ValueError):
        return 0.0
    return 0.0 if result.start_ns is None else (result.end_ns - result.start_ns) / 1e9


def video_problem(video: Path, kept: bool) -> str | None:
    import imageio.v3 as iio

    partial = video.with_name(f".{video.name}.partial{video.suffix}")
    if not kept:
        return f"{video.name} exists after a kill" if video.exists() else None
    if partial.exists():
        return "a partial video was left behind"
    if not video.exists():
        return f"{video.name} missing"
    return None if sum(1 for _ in iio.imiter(video)) > 0 else f"{video.name} has no frames"


def same_files(out: Path, reference: Path) -> str | None:
    for name in ("metrics.csv", "policy.pt"):
        if not (out / name).exists():
            return f"{name} missing after the resume"
        if (out / name).read_bytes() != (reference / name).read_bytes():
            return f"{name} differs from the uninterrupted run's"
    return None


def resume_problem(out: Path, reference: Path) -> str | None:
    """Resume the stopped run (or start it again when it had no checkpoint) and compare with the reference."""
    argv = ["train", "--out", str(out), *TRAIN_FLAGS]
    if (out / "state.pt").exists():
        argv.append("--resume")
    process, _ = spawn(argv)
    _, err = process.communicate(timeout=600)
    if process.returncode != 0:
        return f"resume failed: {err.strip()[:200]}"
    return same_files(out, reference)


# ---- signals -----------------------------------------------------------------------------------------------------


def signal_case(work: Path, command: str, sig: int, rng: random.Random, reference: Path) -> str | None:
    """One command stopped by one signal; what broke, or None."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    log, report, video, out = work / "run.mcap", work / "report.json", work / "run.mp4", work / "run"
    partial = work / ".run.mp4.partial.mp4"
    clock_fd = None
    if command == "train":
        out = reference.parent / "run"  # the reference's own folder name: policy.pt records --out
        shutil.rmtree(out, ignore_errors=True)
        process, _ = spawn(["train", "--out", str(out), "--record", str(log), *TRAIN_FLAGS])
        wanted = rng.randint(1, 30)
        ready = lambda: (out / "metrics.csv").exists() and len((out / "metrics.csv").read_text().splitlines()) > wanted  # noqa: E731
    elif command == "eval --world mujoco":
        process, _ = spawn(["eval", "--policy", str(POLICY), "--world", "mujoco", "--tasks", "100", "--task",
                            "random", "--record", str(log), "--json", str(report), "--no-progress"])
        ready = lambda: len(complete_episodes(log)) >= rng.randint(1, 3)  # noqa: E731
    elif command == "transfer":
        process, _ = spawn(["transfer", "--policy", str(POLICY), "--tasks", "100", "--max-steps", "20", "--record",
                            str(log), "--json", str(report), "--no-progress"])
        ready = lambda: len(complete_episodes(log)) >= rng.randint(1, 4)  # noqa: E731
    elif command == "render":
        process, _ = spawn(["render", "--policy", "optimal", "--map", "paper-30", "--size", "160x120", "--out",
                            str(video), "--record", str(log), "--no-progress"])
        ready = lambda: partial.exists() and partial.stat().st_size > 0  # noqa: E731
    else:
        process, clock_fd = spawn([*FLEET, "--record", str(log), "--video", str(video), "--json", str(report)],
                                  clock=True)
        clock = SimClock(clock_fd)
        ready = lambda: partial.exists() and clock.time > rng.uniform(2.0, 20.0)  # noqa: E731
    if not wait_for(process, ready):
        code, err = stop(process, sig)
        return None if code == 0 and not one_line(err) else f"ended before the signal: {code} {err[-200:]!r}"
    time.sleep(rng.uniform(0.0, 1.0))
    code, err = stop(process, sig)
    killed = code == -signal.SIGKILL
    problems = [exit_problem(code, sig), one_line(err), log_problem(log, killed)]
    if command == "train":
        if code != 0 and not killed:
            from agv_mujoco.agents.policy import read_checkpoint
            from agv_mujoco.runs.training import read_metrics

            saved = read_checkpoint(out / "state.pt")["learner_state"]["episode"]
            rows = len(read_metrics(out / "metrics.csv"))
            if saved != rows:
                problems.append(f"state.pt holds episode {saved} but metrics.csv {rows} rows")
        if killed:
            from agv_mujoco.runs.training import read_metrics

            rows = len(read_metrics(out / "metrics.csv"))
            logged = len(complete_episodes(log.with_name(f"{log.stem}.saved.mcap")))
            if abs(rows - logged) > 1:
                problems.append(f"the salvaged log holds {logged} episodes, metrics.csv {rows}")
        problems.append(resume_problem(out, reference))
    if command in ("render", "fleet --world mujoco"):
        problems.append(video_problem(video, kept=not killed))
    if command in ("eval --world mujoco", "transfer", "fleet --world mujoco") and code != 0 and report.exists():
        problems.append("a report was written by a stopped run")
    if command == "fleet --world mujoco" and killed:
        at_kill = clock.final()
        covered = covered_seconds(log.with_name(f"{log.stem}.saved.mcap"))
        if at_kill - covered > 5.0:
            problems.append(f"the salvaged log covers {covered:.1f} of {at_kill:.1f} simulated seconds")
    return "; ".join(p for p in problems if p) or None


# ---- disk --------------------------------------------------------------------------------------------------------


class SmallDisk:
    """A tmpfs of `size` bytes at `path` (root only), filled to leave a given number of bytes free."""

    def __init__(self, path: Path, size: int = 8 << 20) -> None:
        self.path = path
        path.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                              capture_output=True, check=False)
        if done.returncode != 0:
            raise PermissionError("mounting a tmpfs needs root")

    def fill(self, leave: int) -> None:
        stats = os.statvfs(self.path)
        with (self.path / ".filler").open("ab") as fh:
            fh.write(b"\0" * max(0, stats.f_bavail * stats.f_frsize - leave))

    def read_only(self) -> None:
        subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True, capture_output=True)

    def close(self) -> None:
        subprocess.run(["umount", "-l", str(self.path)], check=False, capture_output=True)


DISK_COMMANDS = {
    "train --record": ["train", "--out", "D/run", "--record", "D/r.mcap", *TRAIN_FLAGS],
    "eval --world mujoco --record": ["eval", "--policy", str(POLICY), "--world", "mujoco", "--tasks", "30",
                                     "--task", "random", "--record", "D/e.mcap", "--json", "D/e.json",
                                     "--no-progress"],
    "transfer --record": ["transfer", "--policy", str(POLICY), "--tasks", "30", "--max-steps", "20", "--record",
                          "D/t.mcap", "--json", "D/t.json", "--no-progress"],
    "render --record": ["render", "--policy", "optimal", "--size", "160x120", "--out", "D/v.mp4", "--record",
                        "D/v.mcap", "--no-progress"],
    "fleet --world mujoco --record": [*FLEET, "--record", "D/f.mcap", "--video", "D/f.mp4", "--json", "D/f.json"],
    "map mjcf": ["map", "mjcf", "paper-30", "--out", "D/w.xml"],
    "export --onnx": ["export", "--policy", str(POLICY), "--onnx", "D/q.onnx"],
}


def disk_case(work: Path, name: str, leave: int | None) -> str | None:
    """`name` on a disk with `leave` bytes free, or (None) on a read-only one."""
    if work.exists():
        shutil.rmtree(work)
    disk = SmallDisk(work / "disk")
    try:
        argv = [a.replace("D/", f"{disk.path}/") for a in DISK_COMMANDS[name]]
        if leave is None:
            disk.read_only()
        else:
            disk.fill(leave)
        process, _ = spawn(argv)
        _, err = process.communicate(timeout=600)
        if process.returncode == 0:
            return None if not err.strip() else f"finished, but said {err.strip()[:200]!r}"
        reason = "No space left on device" if leave is not None else "Read-only file system"
        lines = err.strip().splitlines()
        problems = [one_line(err)]
        if process.returncode != 2 or not lines or reason not in lines[-1] or "cannot write" not in lines[-1]:
            problems.append(f"exit {process.returncode}: {err.strip()[-200:]!r}")
        leftovers = [p.name for p in disk.path.rglob("*") if ".partial" in p.name and p.suffix != ".mp4"]
        if leftovers:
            problems.append(f"temporaries left: {leftovers}")
        for report in disk.path.rglob("*.json"):
            json.loads(report.read_text())
        return "; ".join(p for p in problems if p) or None
    finally:
        disk.close()


# ---- figures -----------------------------------------------------------------------------------------------------


def fleet_kill_coverage(work: Path, rng: random.Random, trials: int) -> list[dict]:
    """Figure 1: per trial the simulated time at the SIGKILL and what the salvaged log covers."""
    from agv_mujoco.recording.salvage import salvage

    full = work / "calibration"
    full.mkdir(parents=True, exist_ok=True)
    process, fd = spawn([*FLEET, "--record", str(full / "f.mcap")], clock=True)
    clock = SimClock(fd)
    process.communicate(timeout=1800)
    length = clock.final()
    rows = []
    for trial in range(trials):
        folder = work / f"kill-{trial}"
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        log = folder / "f.mcap"
        target = rng.uniform(0.02, 0.98) * length
        process, fd = spawn([*FLEET, "--record", str(log)], clock=True)
        clock = SimClock(fd)
        wait_for(process, lambda: clock.time >= target)  # noqa: B023 - read while this trial runs
        process.send_signal(signal.SIGKILL)
        process.communicate(timeout=60)
        at_kill = clock.final()
        salvage(log, folder / "saved.mcap")
        covered = covered_seconds(folder / "saved.mcap")
        rows.append({"trial": trial, "sim_seconds_at_kill": at_kill, "covered_seconds": covered,
                     "share": covered / at_kill if at_kill > 0 else 0.0})
        print(f"fleet kill {trial}: {covered:.2f} of {at_kill:.2f} simulated s ({rows[-1]['share']:.1%})",
              flush=True)
    return rows


def train_interrupt_resume(work: Path, reference: Path, rng: random.Random, trials: int) -> list[dict]:
    """Figure 2: per trial the episode the SIGINT landed in and whether the resumed files are the reference's."""
    from agv_mujoco.runs.training import read_metrics

    out = reference.parent / "run"
    wall = json.loads((reference / "wall.json").read_text())["seconds"] / 40
    rows = []
    for trial in range(trials):
        shutil.rmtree(out, ignore_errors=True)
        wanted = rng.randint(1, 39)
        process, _ = spawn(["train", "--out", str(out), *TRAIN_FLAGS])
        metrics = out / "metrics.csv"
        wait_for(process, lambda: metrics.exists() and len(metrics.read_text().splitlines()) > wanted)  # noqa: B023
        time.sleep(rng.uniform(0.0, wall))  # into the episode in flight
        code, err = stop(process, signal.SIGINT)
        stopped_at = len(read_metrics(metrics)) if metrics.exists() else 0
        problem = resume_problem(out, reference)
        rows.append({"trial": trial, "signal_after_episode": wanted, "stopped_at_episode": stopped_at,
                     "exit_status": code, "stderr": err.strip(), "identical": problem is None,
                     "problem": problem})
        print(f"train SIGINT {trial}: stopped at episode {stopped_at} (exit {code}); resumed "
              f"{'identical' if problem is None else problem}", flush=True)
    return rows


def make_reference(work: Path) -> Path:
    """The uninterrupted training run every train case is compared with, moved aside from its folder name."""
    out, reference = work / "train" / "run", work / "train" / "reference"
    if reference.exists():
        return reference
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    process, _ = spawn(["train", "--out", str(out), *TRAIN_FLAGS])
    _, err = process.communicate(timeout=1200)
    if process.returncode != 0:
        raise RuntimeError(f"the reference run failed: {err}")
    out.rename(reference)
    (reference / "wall.json").write_text(json.dumps({"seconds": time.perf_counter() - start}))
    return reference


def run(args: argparse.Namespace) -> int:
    check_paths(outputs={"--json": args.json})
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="agv-faults-")) if args.work is None else args.work
    reference = make_reference(work)
    suite = Suite()
    sections = set(args.only or ("signals", "disk", "figures"))
    if "signals" in sections:
        for command in ("train", "eval --world mujoco", "transfer", "render", "fleet --world mujoco"):
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                for trial in range(args.trials):
                    suite.add("signals", f"{command} {signal.Signals(sig).name} #{trial}",
                              lambda c=command, s=sig: signal_case(work / "signal", c, s, rng, reference))
    if "disk" in sections:
        try:
            SmallDisk(work / "probe").close()
            root = True
        except PermissionError:
            root = False
            print("disk cases skipped: mounting a tmpfs needs root", flush=True)
        if root:
            for name in DISK_COMMANDS:
                for leave in (0, 50_000, 400_000, None):
                    label = "read-only" if leave is None else f"{leave} bytes free"
                    suite.add("disk", f"{name}, {label}",
                              lambda n=name, free=leave: disk_case(work / "diskcase", n, free))
    result: dict = {"cases": [case.__dict__ for case in suite.cases]}
    if "figures" in sections:
        coverage = fleet_kill_coverage(work / "fleet", rng, args.figure_trials)
        resumes = train_interrupt_resume(work / "train", reference, rng, args.figure_trials)
        result |= {"fleet_kill_coverage": coverage, "train_interrupt_resume": resumes}
    print("\nsection   cases  held")
    for section in ("signals", "disk"):
        cases = [c for c in suite.cases if c.section == section]
        if cases:
            print(f"{section:8} {len(cases):6} {sum(c.held for c in cases):5}")
    if "figures" in sections:
        shares = sorted(row["share"] for row in coverage)
        print(f"\nfleet SIGKILL, salvaged share of the simulated time before the kill ({len(shares)} trials): "
              f"min {shares[0]:.1%}, median {shares[len(shares) // 2]:.1%}, >= 95 % in "
              f"{sum(s >= 0.95 for s in shares)} of {len(shares)}")
        same = sum(row["identical"] for row in resumes)
        print(f"train SIGINT then --resume, metrics.csv and policy.pt identical to the uninterrupted run: {same} of "
              f"{len(resumes)}")
    if args.json is not None:
        from agv_mujoco.core.atomic import atomic_write_json

        atomic_write_json(args.json, result, indent=1)
    if args.work is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if all(c.held for c in suite.cases) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="faults.py", description=__doc__.split("\n\n")[0],
                           epilog=examples("python scripts/bench/faults.py --json faults.json",
                                           "python scripts/bench/faults.py --only signals --trials 1"))
    parser.add_argument("--trials", type=positive_int, default=2, help="trials per command and signal")
    parser.add_argument("--figure-trials", type=positive_int, default=20, help="trials for each of the two figures")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed of the moments the signals come")
    parser.add_argument("--only", nargs="+", choices=("signals", "disk", "figures"), help="only these sections")
    parser.add_argument("--work", type=Path, help="keep the runs in this folder (default: a temporary one)")
    parser.add_argument("--json", type=Path, metavar="FILE.json", help="write every case and trial here")
    return parser


def main() -> int:
    return run(build_parser().parse_args())


if __name__ == "__main__":
    raise SystemExit(run_script(main))
