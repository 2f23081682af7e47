"""Paired measurement, shared by every benchmark in scripts/bench/: interleaved repeats of the sides being compared,
per-round figures, their median and spread, CPU time beside wall time, the versions each side ran on, and a verdict
only when the spread allows one.

Why paired: on a machine shared with other jobs the speed of one side drifts by tens of per cent within a minute,
so a figure built from the best of three runs of A followed by the best of three runs of B can land on either side
of its target from one run to the next.  Here every round runs each side once, back to back, in an order rotated
from round to round (A B, B A, A B, ... for two sides: neither always runs first or right after a third), and each
figure is computed *within* a round (A's rate over B's in the same round), so a change of the machine's load
between rounds cancels out.  The figure reported is the median over rounds, with its quartiles as the spread.

The verdict against a target reads the whole spread, not the median: "met" when even the unfavourable quartile
meets the target, "not met" when even the favourable one misses it, and "inconclusive" in between, when the same
command could give either answer on the next run.  Repeat it with more rounds, or on a quieter machine.

Every side records the versions it ran on (`versions`): this checkout, the Python packages the figure depends on,
and for a peer in another interpreter or revision, that one's.  `machine` records the CPU and the load.

A benchmark builds `Side`s, runs `rounds`, turns the samples into `Figure`s and calls `report` (a Markdown table,
and with ``--json`` a file that ``scripts/bench/all.py`` collects).
"""

from __future__ import annotations

import gc
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Sample:
    """One timed run of one side: the work it did (moves, env steps, frames, ...) and the CPU and wall seconds."""

    work: float
    cpu: float
    wall: float

    def seconds(self, basis: str) -> float:
        return self.cpu if basis == "cpu" else self.wall

    def rate(self, basis: str) -> float:
        """Work per second on that clock."""
        return self.work / self.seconds(basis)


def timed(run: Callable[[], float], children: bool = False) -> Sample:
    """Run `run` (which returns the work it did) once, after a garbage collection so that it pays for no earlier
    run's garbage, and time it: CPU seconds of this process (every thread), plus those of the child processes it
    waited for when `children` (an encoder, a worker pool), and wall seconds."""
    gc.collect()
    kids = resource.getrusage(resource.RUSAGE_CHILDREN) if children else None
    cpu, wall = time.process_time(), time.perf_counter()
    work = run()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    if kids is not None:
        now = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu += (now.ru_utime - kids.ru_utime) + (now.ru_stime - kids.ru_stime)
    return Sample(float(work), cpu, wall)


@dataclass
class Side:
    """One contender of a benchmark: how to run it once (`run` returns a `Sample`) and what it ran on."""

    name: str
    run: Callable[[], Sample]
    versions: dict[str, str]


def rounds(sides: Sequence[Side], repeats: int, warmup: int = 1,
           progress: Callable[[str], None] | None = None) -> list[dict[str, Sample]]:
    """Run every side `warmup` times untimed (imports, caches, a first compile), then `repeats` rounds in which
    every side runs once, the order rotated by one each round.  Returns one {side name: sample} per round."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    for _ in range(warmup):
        for side in sides:
            side.run()
    out = []
    for r in range(repeats):
        k = r % len(sides)
        round_samples = {side.name: side.run() for side in [*sides[k:], *sides[:k]]}
        out.append({side.name: round_samples[side.name] for side in sides})
        if progress is not None:
            progress(f"round {r + 1}/{repeats}: " + ", ".join(
                f"{name} {s.work / s.cpu:,.1f}/CPU-s" for name, s in out[-1].items()))
    return out


@dataclass(frozen=True)
class Spread:
    """Median and quartiles of per-round values."""

    median: float
    low: float
    high: float

    @classmethod
    def of(cls, values: Sequence[float]) -> Spread:
        if len(values) == 1:
            return cls(values[0], values[0], values[0])
        low, median, high = statistics.quantiles(values, n=4, method="inclusive")
        return cls(median, low, high)


@dataclass(frozen=True)
class Target:
    """A figure's target: at least (or, with ``at_least=False``, at most) `bound`."""

    bound: float
    at_least: bool = True

    def verdict(self, spread: Spread) -> str:
        """"met" when the unfavourable quartile meets the target, "not met" when the favourable one misses it,
        "inconclusive" when the spread straddles it."""
        worst, best = (spread.low, spread.high) if self.at_least else (spread.high, spread.low)
        if self._meets(worst):
            return "met"
        if not self._meets(best):
            return "not met"
        return "inconclusive"

    def _meets(self, value: float) -> bool:
        return value >= self.bound if self.at_least else value <= self.bound

    def text(self, unit: str) -> str:
        return f"{'≥' if self.at_least else '≤'} {format_value(self.bound, unit)}"


@dataclass
class Figure:
    """One reported figure: per-round values on both clocks, the target and the verdict on `basis`, and the
    versions of the sides it compares."""

    name: str
    unit: str
    """"×" for a ratio, "%" for an overhead, or a rate's unit ("frames/s", "ms/step", ...)."""
    cpu: list[float]
    wall: list[float]
    target: Target | None = None
    basis: str = "cpu"
    """The clock the verdict reads (wall for a parallel speed-up, whose point is elapsed time)."""
    sides: dict[str, dict[str, str]] = field(default_factory=dict)

    def spread(self, basis: str | None = None) -> Spread:
        return Spread.of(self.cpu if (basis or self.basis) == "cpu" else self.wall)

    @property
    def verdict(self) -> str:
        return "-" if self.target is None else self.target.verdict(self.spread())

    def to_json(self) -> dict:
        return {"name": self.name, "unit": self.unit, "cpu": self.cpu, "wall": self.wall, "basis": self.basis,
                "target": None if self.target is None else asdict(self.target), "sides": self.sides,
                "verdict": self.verdict}

    @classmethod
    def from_json(cls, data: dict) -> Figure:
        target = None if data["target"] is None else Target(**data["target"])
        return cls(data["name"], data["unit"], data["cpu"], data["wall"], target, data["basis"], data["sides"])


def figure(name: str, unit: str, samples: list[dict[str, Sample]], value: Callable[[dict[str, Sample], str], float],
           sides: Iterable[Side], target: Target | None = None, basis: str = "cpu") -> Figure:
    """A figure whose value in a round is `value(that round's samples, clock)`, on both clocks."""
    sides = list(sides)
    return Figure(name, unit, [value(s, "cpu") for s in samples], [value(s, "wall") for s in samples], target, basis,
                  {side.name: side.versions for side in sides})


def ratio(samples: list[dict[str, Sample]], a: Side, b: Side, name: str, target: Target | None = None,
          basis: str = "cpu") -> Figure:
    """A's rate over B's, within each round."""
    return figure(name, "×", samples, lambda s, c: s[a.name].rate(c) / s[b.name].rate(c), (a, b), target, basis)


def overhead(samples: list[dict[str, Sample]], a: Side, b: Side, name: str, target: Target | None = None) -> Figure:
    """What A's time adds to B's for the same work, in per cent, within each round."""
    return figure(name, "%", samples, lambda s, c: 100 * (s[a.name].seconds(c) / s[b.name].seconds(c) - 1), (a, b),
                  target)


def rate(samples: list[dict[str, Sample]], a: Side, name: str, unit: str, target: Target | None = None,
         scale: float = 1.0, inverse: bool = False) -> Figure:
    """A's own rate (work per second times `scale`), or with `inverse` its seconds per work times `scale`."""
    def value(s: dict[str, Sample], clock: str) -> float:
        r = s[a.name].rate(clock)
        return scale / r if inverse else scale * r

    return figure(name, unit, samples, value, (a,), target)


# -- peers in another process ----------------------------------------------------------------------------------

class Worker:
    """A peer in a long-lived process of its own (another interpreter, another revision of this project): it reads
    one JSON request per line on stdin and answers each with one JSON line (`serve`), so its runs interleave with
    this process's in the same rounds, and its imports and start-up are paid once, outside every timing."""

    def __init__(self, argv: Sequence[str], env: dict[str, str] | None = None, cwd: str | Path | None = None) -> None:
        self._process = subprocess.Popen(list(argv), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True, env=env, cwd=cwd)

    def __call__(self, request: object) -> dict:
        process = self._process
        try:
            process.stdin.write(json.dumps(request) + "\n")
            process.stdin.flush()
            line = process.stdout.readline()
        except BrokenPipeError:
            line = ""
        if not line:
            process.wait()
            tail = process.stderr.read().strip().splitlines()[-3:]
            raise RuntimeError(f"peer process ended (exit {process.returncode}): {' / '.join(tail)}")
        return json.loads(line)

    def close(self) -> None:
        if self._process.poll() is None:
            self._process.stdin.close()
            self._process.wait(timeout=60)

    def __enter__(self) -> Worker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve(handle: Callable[[dict], dict]) -> None:
    """The peer's side of `Worker`: answer every request line on stdin with `handle`'s JSON, until stdin closes."""
    for line in sys.stdin:
        print(json.dumps(handle(json.loads(line))), flush=True)


def remote_sample(answer: dict) -> Sample:
    """A `Sample` a peer timed itself (its own CPU and wall seconds) and sent back as {"work", "cpu", "wall"}."""
    return Sample(float(answer["work"]), float(answer["cpu"]), float(answer["wall"]))


# -- versions and the machine -------------------------------------------------------------------------------------

PACKAGES = ("mujoco", "numpy", "torch", "gymnasium")
"""What every figure of this project depends on: the physics, the arrays, the learner, the env API."""


def package_versions(names: Iterable[str]) -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def checkout() -> str:
    """This checkout's commit, with "+changes" when the working tree differs from it."""
    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    return commit + ("+changes" if git("status", "--porcelain", "--untracked-files=no", "--", "agv_mujoco") else "")


def versions(*extra: str, revision: str | None = None) -> dict[str, str]:
    """What a side in this interpreter runs on: this project (its commit, or `revision` for a peer exported from
    git), Python and `PACKAGES` plus `extra`."""
    return {"agv-mujoco": revision or checkout(), **package_versions([*PACKAGES, *extra])}


def foreign_versions(python: str | Path, names: Iterable[str]) -> dict[str, str]:
    """The versions in another interpreter (a peer's own virtual environment)."""
    code = ("import json, platform; from importlib import metadata\n"
            "def v(n):\n    try:\n        return metadata.version(n)\n"
            "    except metadata.PackageNotFoundError:\n        return 'not installed'\n"
            f"print(json.dumps({{'python': platform.python_version(), **{{n: v(n) for n in {list(names)!r}}}}}))")
    done = subprocess.run([str(python), "-I", "-c", code], capture_output=True, text=True)
    return json.loads(done.stdout) if done.returncode == 0 else {"python": f"{python}: cannot run"}


def machine() -> dict[str, str]:
    """The CPU, the cores this process may use, and the load average (1 minute) now."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"cpu": model, "cores": str(cores), "load": f"{os.getloadavg()[0]:.1f}"}


def versions_text(sides: dict[str, dict[str, str]]) -> str:
    """One line per side: its name and what it ran on (sides with the same versions share a line)."""
    groups: dict[str, list[str]] = {}
    for name, v in sides.items():
        groups.setdefault(", ".join(f"{k} {val}" for k, val in v.items()), []).append(name)
    if len(groups) == 1:
        return f"- every side: {next(iter(groups))}"
    return "\n".join(f"- {' / '.join(names)}: {text}" for text, names in groups.items())


# -- output ---------------------------------------------------------------------------------------------------------

def number(value: float, unit: str) -> str:
    if unit == "×":
        return f"{value:.2f}"
    if unit == "%":
        return f"{value:+.1f}"
    return f"{value:,.3g}" if abs(value) < 100 else f"{value:,.0f}"


def format_value(value: float, unit: str) -> str:
    return number(value, unit) + ("×" if unit == "×" else f" {unit}")


def spread_text(s: Spread, unit: str) -> str:
    """"0.88× [0.86 – 0.89]", "128 [126 – 129] frames/s": the median, the quartiles, the unit once."""
    if unit == "×":
        return f"{number(s.median, unit)}× [{number(s.low, unit)} – {number(s.high, unit)}]"
    return f"{number(s.median, unit)} [{number(s.low, unit)} – {number(s.high, unit)}] {unit}"


def table(figures: Sequence[Figure]) -> str:
    """The figures as a Markdown table: median [quartiles] on the verdict's clock and on the other one."""
    lines = ["| figure | median [quartiles], CPU time | wall time | target | verdict | rounds |",
             "| --- | --- | --- | --- | --- | --- |"]
    for f in figures:
        cpu, wall = spread_text(f.spread("cpu"), f.unit), spread_text(f.spread("wall"), f.unit)
        if f.basis == "wall":
            cpu, wall = f"({cpu})", f"**{wall}**"
        target = "-" if f.target is None else f.target.text(f.unit)
        lines.append(f"| {f.name} | {cpu} | {wall} | {target} | {f.verdict} | {len(f.cpu)} |")
    return "\n".join(lines)


def add_arguments(parser, repeats: int) -> None:
    """The options every benchmark shares (the CLI's argument types: a bad value is one line and exit 2)."""
    from agv_mujoco.cli.common import positive_int

    parser.add_argument("--repeats", type=positive_int, default=repeats,
                        help="paired rounds: each runs every side once, in a rotated order")
    parser.add_argument("--json", type=Path, help="also write the figures here (scripts/bench/all.py reads it)")


def parse_args(parser, argv: list[str] | None):
    """Parse, then refuse an unwritable ``--json`` before any work."""
    from agv_mujoco.cli.common import check_paths

    args = parser.parse_args(argv)
    check_paths(outputs={"--json": args.json})
    return args


def report(benchmark: str, figures: Sequence[Figure], json_path: Path | None, started: dict[str, str]) -> int:
    """Print the figures, the versions of their sides and the machine; write them to `json_path` if given.
    Returns the exit status: 0 when no figure's verdict is "not met" or "inconclusive", else 1."""
    ended = machine()
    sides: dict[str, dict[str, str]] = {}
    for f in figures:
        sides.update(f.sides)
    print(f"\n{benchmark}: {len(figures[0].cpu) if figures else 0} paired rounds, order rotated each round; "
          "figures within a round, median [quartiles] over rounds\n")
    print(table(figures))
    print(f"\nmachine: {started['cpu']}, {started['cores']} cores for this process, load average "
          f"{started['load']} at the start and {ended['load']} at the end")
    print("versions:\n" + versions_text(sides))
    if json_path is not None:
        from agv_mujoco.core.atomic import atomic_write_text

        payload = {"benchmark": benchmark, "command": " ".join(["python", *sys.argv]), "machine": {
            **started, "load_end": ended["load"]}, "figures": [f.to_json() for f in figures]}
        atomic_write_text(json_path, json.dumps(payload, indent=1, ensure_ascii=False) + "\n")
    return 0 if all(f.verdict in ("met", "-") for f in figures) else 1
