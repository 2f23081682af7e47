"""The bad-input suite: every command, called in-process as a user would type it, with maps, values, files and paths
that are wrong.  Each case asserts exit status 2, exactly one line on stderr naming the argument and the problem, no
traceback, and that the folder it ran in is byte for byte as before (nothing half-written, no input overwritten).

Unwritable paths: the tests run as root here, for whom a read-only folder is still writable, so they use paths that
no user can write whatever the permission bits: a path under a regular file, a folder where a file is expected, and
/proc, which takes no new files.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from cli_helpers import run_cli as run

from agv_mujoco.cli import main
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.runs.training import TrainConfig, train

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "policies" / "bper-paper10.pt"



def snapshot(folder: Path) -> dict[str, str]:
    """Every file and folder under `folder` with a hash of its bytes, to tell whether anything was written."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """A folder with the inputs the cases refer to; each case gets its own copy (`case_dir`)."""
    ws = tmp_path_factory.mktemp("inputs")
    shutil.copy(SHIPPED, ws / "policy.pt")
    (ws / "map.txt").write_text("S...\n.#..\n...G\n")
    (ws / "bad.txt").write_text("S..\n.x.\n..G\n")
    (ws / "nostart.txt").write_text("...\n.#.\n..G\n")
    (ws / "walled.txt").write_text("S.#.\n###.\n...G\n")
    (ws / "empty.txt").write_text("")
    (ws / "garbage.pt").write_bytes(b"not a checkpoint at all")
    (ws / "afile").write_text("a regular file\n")
    (ws / "adir").mkdir()
    (ws / "text.mcap").write_text("this is not an mcap file\n")
    run_dir = ws / "oldrun"
    run_dir.mkdir()
    (run_dir / "config.json").write_text("{}\n")
    (run_dir / "metrics.csv").write_text("episode\n0\n")
    for name, config in (("broken", "{}\n"), ("policyrun", json.dumps({"train": {"episodes": 5}}))):
        (ws / name).mkdir()
        (ws / name / "config.json").write_text(config)
        shutil.copy(SHIPPED, ws / name / "state.pt")
    (ws / "olddemo" / "train").mkdir(parents=True)
    (ws / "olddemo" / "train" / "metrics.csv").write_text("episode\n0\n")
    (ws / "small.txt").write_text("cell_size: 0.5\nS...\n.#..\n...G\n")
    shutil.copy(ROOT / "policies" / "fleet-heuristic-8.pt", ws / "fleet.pt")
    train(TrainConfig(episodes=3, checkpoint_every=2, mdp=MDPConfig(max_steps=30), out=str(ws / "goodrun")),
          progress=False, tensorboard=False)  # a run a resume can continue: state.pt at episode 3
    for name, damage in DAMAGED_RUNS.items():
        shutil.copytree(ws / "goodrun", ws / name)
        damage(ws / name)
    return ws


def _edit(path: Path, change) -> None:
    path.write_text(change(path.read_text()))


DAMAGED_RUNS = {
    "badrow": lambda run: _edit(run / "metrics.csv", lambda t: t.replace("\n1,", "\n1,x", 1)),
    "cutrows": lambda run: _edit(run / "metrics.csv", lambda t: "\n".join(t.splitlines()[:2]) + "\n"),
    "noheader": lambda run: _edit(run / "metrics.csv", lambda t: t.split("\n", 1)[1]),
    "nometrics": lambda run: (run / "metrics.csv").unlink(),
    "badconfig": lambda run: (run / "config.json").write_text("{not json"),
    "badstate": lambda run: (run / "state.pt").write_bytes(b"half a checkpoint"),
    "binarymetrics": lambda run: (run / "metrics.csv").write_bytes(b"\xff\xfe\x00garbage"),
}
"""Run folders a resume must refuse before touching any of their files, each a copy of a good run damaged once."""


@pytest.fixture(scope="module")
def log(workspace, tmp_path_factory) -> Path:
    """A valid MCAP run log: two greedy evaluation episodes, recorded."""
    path = tmp_path_factory.mktemp("log") / "eval.mcap"
    assert main(["eval", "--policy", str(SHIPPED), "--tasks", "2", "--record", str(path), "--no-progress"]) == 0
    return path


@pytest.fixture
def case_dir(workspace, tmp_path) -> Path:
    folder = tmp_path / "ws"
    shutil.copytree(workspace, folder)
    return folder


def expand(argv: list[str], folder: Path, log: Path | None = None) -> list[str]:
    """WS/ in an argument is the case's folder; LOG the recorded log."""
    out = []
    for a in argv:
        a = a.replace("WS/", f"{folder}/")
        if log is not None:
            a = a.replace("LOG", str(log))
        out.append(a)
    return out


CASES = {
    # ---- maps
    "map check: unknown character": (["map", "check", "WS/bad.txt"], "line 2, column 2: unknown character"),
    "map check: missing file": (["map", "check", "WS/none.txt"], "no such map file"),
    "map check: a folder": (["map", "check", "WS/adir"], "adir"),
    "map check: empty file": (["map", "check", "WS/empty.txt"], "empty"),
    "map check: no start": (["map", "check", "WS/nostart.txt"], "start"),
    "map check: goal unreachable": (["map", "check", "WS/walled.txt"], "reach"),
    "map show: unknown name": (["map", "show", "nowhere-map"], "not a shipped map"),
    "map show: bad map, --png not written": (["map", "show", "WS/bad.txt", "--png", "WS/m.png"], "column 2"),
    "map show: --png over the map": (["map", "show", "WS/map.txt", "--png", "WS/map.txt"], "--png"),
    "map mjcf: bad map": (["map", "mjcf", "WS/bad.txt", "--out", "WS/w.xml"], "unknown character"),
    "map mjcf: --out over the map": (["map", "mjcf", "WS/map.txt", "--out", "WS/map.txt"], "--out"),
    "map mjcf: --out under a file": (["map", "mjcf", "paper-10", "--out", "WS/afile/w.xml"], "is a file"),
    "map generate: size": (["map", "generate", "--size", "3"], "ROWSxCOLS"),
    "map generate: huge size": (["map", "generate", "--size", "2000x5"], "outside the supported"),
    "map generate: density word": (["map", "generate", "--density", "high"], "--density: invalid number"),
    "map generate: density > 1": (["map", "generate", "--density", "1.5"], "--density: must be between 0 and 1"),
    "map generate: aisle 0": (["map", "generate", "--kind", "warehouse", "--aisle", "0"], "--aisle: must be at"),
    "map generate: negative docks": (["map", "generate", "--docks", "-1"], "--docks: must be 0 or more"),
    "map generate: negative seed": (["map", "generate", "--seed", "-1"], "--seed: must be 0 or more"),
    "map generate: unknown kind": (["map", "generate", "--kind", "castle"], "invalid choice"),
    "map generate: --out a folder": (["map", "generate", "--out", "WS/adir"], "is a directory"),
    "map generate: --out in /proc": (["map", "generate", "--out", "/proc/agv-map.txt"], "cannot write in /proc"),
    "map: unknown subcommand": (["map", "frobnicate"], "invalid choice"),
    "train: bad map, no run folder": (["train", "--map", "WS/bad.txt", "--out", "WS/run", "--record", "WS/r.mcap"],
                                      "unknown character"),
    "train: unknown map": (["train", "--map", "nowhere", "--out", "WS/run"], "nowhere"),
    "train: bad generator size": (["train", "--map", "random:0x10", "--out", "WS/run"], "random:0x10"),
    "eval: bad map, no log": (["eval", "--policy", "WS/policy.pt", "--map", "WS/bad.txt", "--record", "WS/e.mcap"],
                              "unknown character"),
    "render: bad map": (["render", "--policy", "optimal", "--map", "WS/bad.txt", "--out", "WS/v.mp4"], "column 2"),
    "transfer: bad map, no log": (["transfer", "--policy", "WS/policy.pt", "--map", "WS/bad.txt", "--record",
                                   "WS/t.mcap"], "unknown character"),
    "demo: not a single map": (["demo", "--map", "random:10x10", "--out", "WS/demo"], "single map"),
    # ---- values: learner, MDP, physics (checked against the config fields' declared types and ranges)
    "--set lr=abc": (["train", "--set", "lr=abc", "--out", "WS/run"], "--set lr=abc: input should be a valid number"),
    "--set hidden=abc": (["train", "--set", "hidden=abc", "--out", "WS/run"], "--set hidden=abc"),
    "--set hidden=[0]": (["train", "--set", "hidden=[0]", "--out", "WS/run"], "--set hidden[0]=[0]"),
    "--set hidden=[]": (["train", "--set", "hidden=[]", "--out", "WS/run"], "--set hidden=[]"),
    "--set batch_size=0": (["train", "--set", "batch_size=0", "--out", "WS/run"], "greater than or equal to 1"),
    "--set batch_size=1.5": (["train", "--set", "batch_size=1.5", "--out", "WS/run"], "valid integer"),
    "--set lr=-1": (["train", "--set", "lr=-1", "--out", "WS/run"], "--set lr=-1: input should be greater than 0"),
    "--set lr=NaN": (["train", "--set", "lr=NaN", "--out", "WS/run"], "finite number"),
    "--set gamma=2": (["train", "--set", "gamma=2", "--out", "WS/run"], "a number from 0 to 1"),
    "--set double=maybe": (["train", "--set", "double=maybe", "--out", "WS/run"], "valid boolean"),
    "--set replay=ring": (["train", "--set", "replay=ring", "--out", "WS/run"], "'uniform' or 'prioritized'"),
    "--set batch_size > buffer_size": (["train", "--set", "batch_size=64", "--set", "buffer_size=32", "--out",
                                         "WS/run"], "batch_size 64 exceeds buffer_size 32"),
    "--set buffer_size below learning_starts": (["train", "--set", "buffer_size=100", "--out", "WS/run"],
                                                "updates never start"),
    "--set unknown key": (["train", "--set", "lrr=0.1", "--out", "WS/run"], "unknown option lrr; did you mean lr?"),
    "--set without =": (["train", "--set", "lr", "--out", "WS/run"], "--set expects KEY=VALUE"),
    "--mdp observation_extension=bogus": (["train", "--mdp", "observation_extension=bogus", "--out", "WS/run"],
                                          "'none', 'offset' or 'position'"),
    "--mdp max_steps=0": (["train", "--mdp", "max_steps=0", "--out", "WS/run"], "--mdp max_steps=0"),
    "--mdp unknown key": (["train", "--mdp", "goal=1", "--out", "WS/run"], "--mdp: unknown option goal"),
    "train --episodes 0": (["train", "--episodes", "0", "--out", "WS/run"], "--episodes: must be at least 1"),
    "train --episodes abc": (["train", "--episodes", "abc", "--out", "WS/run"], "--episodes: invalid integer"),
    "train --seed -1": (["train", "--seed", "-1", "--out", "WS/run"], "--seed: must be 0 or more"),
    "train --algo": (["train", "--algo", "sarsa", "--out", "WS/run"], "invalid choice"),
    "train --checkpoint-every 0": (["train", "--checkpoint-every", "0", "--out", "WS/run"], "--checkpoint-every"),
    "train --resume --force": (["train", "--resume", "--force", "--out", "WS/run"], "not allowed with"),
    "sweep --maps unknown": (["sweep", "--quick", "--maps", "nowhere", "--out", "WS/runs", "--docs", "WS/docs"],
                             "--maps nowhere: not a shipped map"),
    "sweep --maps without a digit": (["sweep", "--quick", "--maps", "warehouse", "--out", "WS/runs", "--docs",
                                      "WS/docs"], "--maps warehouse: not a shipped map"),
    "sweep --maps a map file": (["sweep", "--quick", "--maps", "WS/map.txt", "--out", "WS/runs", "--docs", "WS/docs"],
                                "a map file; the paper group trains on shipped maps by name"),
    "sweep --seeds 0": (["sweep", "--seeds", "0", "--out", "WS/runs", "--docs", "WS/docs"],
                        "--seeds: must be at least 1"),
    "sweep --ray to an address nobody serves": (["sweep", "--quick", "--ray", "127.0.0.1:1", "--out", "WS/runs",
                                                 "--docs", "WS/docs"], "--ray 127.0.0.1:1: "),
    "train: --out missing": (["train"], "--out"),
    "eval --tasks 0": (["eval", "--policy", "WS/policy.pt", "--tasks", "0"], "--tasks: must be at least 1"),
    "eval --tau 0": (["eval", "--policy", "WS/policy.pt", "--tau", "0"], "--tau: must be a positive number"),
    "eval --tau inf": (["eval", "--policy", "WS/policy.pt", "--tau", "inf"], "--tau: must be a positive number"),
    "eval softmax + loop memory": (["eval", "--policy", "WS/policy.pt", "--mode", "softmax", "--loop-memory"],
                                   "--loop-memory"),
    "eval --mode": (["eval", "--policy", "WS/policy.pt", "--mode", "best"], "invalid choice"),
    "eval --world": (["eval", "--policy", "WS/policy.pt", "--world", "isaac"], "invalid choice"),
    "eval --field unknown": (["eval", "--policy", "WS/policy.pt", "--field", "sideways"], "invalid choice"),
    "eval --field without people": (["eval", "--policy", "WS/policy.pt", "--field", "halt"], "add --dynamic"),
    "eval --field on a baseline": (["eval", "--policy", "baseline:astar", "--dynamic", "--field", "halt"],
                                   "--field guards a policy file"),
    "--physics start_heading_deg=None": (["transfer", "--policy", "WS/policy.pt", "--physics",
                                          "start_heading_deg=None"], "--physics start_heading_deg=None"),
    "--physics floor_friction=-1": (["transfer", "--policy", "WS/policy.pt", "--physics", "floor_friction=-1"],
                                    "greater than 0"),
    "--physics timestep=abc": (["transfer", "--policy", "WS/policy.pt", "--physics", "timestep=abc"],
                               "--physics timestep=abc"),
    "--physics unknown key": (["transfer", "--policy", "WS/policy.pt", "--physics", "wheels=3"],
                              "--physics: unknown option wheels"),
    "--physics control faster than physics": (["transfer", "--policy", "WS/policy.pt", "--physics",
                                               "control_hz=10000"], "faster than the physics step"),
    "transfer --workers 0": (["transfer", "--policy", "WS/policy.pt", "--workers", "0"], "--workers"),
    "transfer --max-steps 0": (["transfer", "--policy", "WS/policy.pt", "--max-steps", "0"], "--max-steps"),
    "transfer --record with workers": (["transfer", "--policy", "WS/policy.pt", "--record", "WS/t.mcap",
                                        "--workers", "2"], "needs --workers 1"),
    "render --max-steps 0": (["render", "--policy", "optimal", "--max-steps", "0", "--out", "WS/v.mp4"],
                             "--max-steps: must be at least 1"),
    "render --size 0x10": (["render", "--policy", "optimal", "--size", "0x10", "--out", "WS/v.mp4"], "--size"),
    "render --size too big": (["render", "--policy", "optimal", "--size", "4000x4000", "--out", "WS/v.mp4"],
                              "offscreen buffer"),
    "render --fps 0": (["render", "--policy", "optimal", "--fps", "0", "--out", "WS/v.mp4"], "--fps"),
    "render --camera": (["render", "--policy", "optimal", "--camera", "side", "--out", "WS/v.mp4"], "invalid choice"),
    "render --out not mp4": (["render", "--policy", "optimal", "--out", "WS/v.avi"], "ending in .mp4"),
    "demo --episodes 0": (["demo", "--episodes", "0", "--out", "WS/demo"], "--episodes: must be at least 1"),
    "demo --tasks -3": (["demo", "--tasks", "-3", "--out", "WS/demo"], "--tasks"),
    # ---- files
    "eval: missing policy": (["eval", "--policy", "WS/none.pt"], "--policy"),
    "eval: policy is a folder": (["eval", "--policy", "WS/adir"], "is a directory"),
    "eval: garbage policy": (["eval", "--policy", "WS/garbage.pt"], "not a policy checkpoint"),
    "eval: a map as policy": (["eval", "--policy", "WS/map.txt"], "not a policy checkpoint"),
    "render: missing policy": (["render", "--policy", "WS/none.pt", "--out", "WS/v.mp4"], "no such file"),
    "transfer: garbage policy": (["transfer", "--policy", "WS/garbage.pt"], "not a policy checkpoint"),
    "transfer: unknown baseline": (["transfer", "--policy", "baseline:nope"], "unknown baseline 'nope'"),
    "inspect: missing log": (["inspect", "WS/none.mcap"], "no such file"),
    "inspect: a folder": (["inspect", "WS/adir"], "is a directory"),
    "inspect: not an mcap": (["inspect", "WS/text.mcap"], "text.mcap"),
    "inspect --episode -1": (["inspect", "LOG", "--episode", "-1"], "--episode: must be 0 or more"),
    "inspect --episode not recorded": (["inspect", "LOG", "--episode", "99"], "episode 99 is not in"),
    "inspect --salvage over the input": (["inspect", "LOG", "--salvage", "LOG"], "--salvage"),
    "inspect --csv over the input": (["inspect", "LOG", "--csv", "LOG"], "--csv"),
    "inspect two actions": (["inspect", "LOG", "--check", "--csv", "WS/x.csv"], "not allowed with"),
    "train --resume without state": (["train", "--resume", "--out", "WS/adir"], "nothing to resume"),
    "train --resume: broken config.json": (["train", "--resume", "--out", "WS/broken"], "not a run configuration"),
    "train --resume: state.pt is a policy": (["train", "--resume", "--out", "WS/policyrun"], "is a policy, not a"),
    "train: --out holds another run": (["train", "--out", "WS/oldrun"], "already holds a run; --resume"),
    # ---- paths and permissions
    "eval --record over the policy": (["eval", "--policy", "WS/policy.pt", "--record", "WS/policy.pt"],
                                      "is also the --policy input"),
    "eval --json over the policy": (["eval", "--policy", "WS/policy.pt", "--json", "WS/policy.pt"],
                                    "is also the --policy input"),
    "eval --json = --record": (["eval", "--policy", "WS/policy.pt", "--json", "WS/x", "--record", "WS/x"],
                               "is also the --json output"),
    "eval --json a folder": (["eval", "--policy", "WS/policy.pt", "--json", "WS/adir"], "is a directory"),
    "eval --json under a file": (["eval", "--policy", "WS/policy.pt", "--json", "WS/afile/r.json"], "is a file"),
    "eval --json in /proc": (["eval", "--policy", "WS/policy.pt", "--json", "/proc/agv/r.json"], "cannot write in"),
    "eval --record under a file": (["eval", "--policy", "WS/policy.pt", "--record", "WS/afile/x.mcap"], "is a file"),
    "train --out is a file": (["train", "--out", "WS/afile"], "is a file, not a folder"),
    "train --out under a file": (["train", "--out", "WS/afile/run"], "is a file"),
    "train --out in /proc": (["train", "--out", "/proc/agv-run"], "cannot write in /proc"),
    "train --record in /proc": (["train", "--out", "WS/run", "--record", "/proc/x.mcap"], "cannot write in /proc"),
    "train --record over the map": (["train", "--map", "WS/map.txt", "--out", "WS/run", "--record", "WS/map.txt"],
                                    "is also the --map input"),
    "render --out over the policy": (["render", "--policy", "WS/policy.pt", "--out", "WS/policy.pt"],
                                     "is also the --policy input"),
    "render --out in /proc": (["render", "--policy", "optimal", "--out", "/proc/v.mp4"], "cannot write in /proc"),
    "render --out a folder": (["render", "--policy", "optimal", "--out", "WS/adir"], "is a directory"),
    "render --record = --out": (["render", "--policy", "optimal", "--out", "WS/v.mp4", "--record", "WS/v.mp4"],
                                "is also the --out output"),
    "transfer --json under a file": (["transfer", "--policy", "WS/policy.pt", "--json", "WS/afile/t.json"],
                                     "is a file"),
    "transfer --record over the policy": (["transfer", "--policy", "WS/policy.pt", "--record", "WS/policy.pt"],
                                          "is also the --policy input"),
    "inspect --csv in /proc": (["inspect", "LOG", "--csv", "/proc/steps.csv"], "cannot write in /proc"),
    "inspect --salvage under a file": (["inspect", "LOG", "--salvage", "WS/afile/s.mcap"], "is a file"),
    "demo: --out holds a demo run": (["demo", "--out", "WS/olddemo"], "already holds a demo run; --force"),
    "demo --out is a file": (["demo", "--out", "WS/afile"], "is a file, not a folder"),
    # ---- fleet
    "fleet --agvs 0": (["fleet", "--agvs", "0"], "--agvs: must be at least 1"),
    "fleet: task file of another map": (["fleet", "--map", "WS/map.txt", "--task-file", "WS/bad.txt"],
                                        "not JSON"),
    # ---- benchmarks
    "bench fleet: unknown suite": (["bench", "fleet", "--suite", "nope"], "invalid choice"),
    "bench fleet: too many agents": (["bench", "fleet", "--suite", "pogema-warehouse", "--agents", "193",
                                      "--no-replay"], "at most 192"),
    "fleet: more AGVs than cells": (["fleet", "--map", "WS/map.txt", "--agvs", "20", "--json", "WS/f.json"],
                                    "do not fit"),
    "fleet: bad map": (["fleet", "--map", "WS/bad.txt", "--json", "WS/f.json"], "unknown character"),
    "fleet --planner": (["fleet", "--planner", "astar"], "invalid choice"),
    "fleet: planner and policy": (["fleet", "--planner", "pibt", "--policy", "WS/policy.pt"], "not allowed with"),
    "fleet: garbage policy": (["fleet", "--policy", "WS/garbage.pt", "--json", "WS/f.json"], "not a policy"),
    "fleet --json over the map": (["fleet", "--map", "WS/map.txt", "--agvs", "2", "--json", "WS/map.txt"],
                                  "is also the --map input"),
    "fleet --video on the grid": (["fleet", "--video", "WS/f.mp4"], "--video needs --world mujoco"),
    "fleet --execution without a policy": (["fleet", "--planner", "pibt", "--execution", "shield"],
                                           "--execution needs --policy"),
    "fleet train --gamma 1": (["fleet", "train", "--gamma", "1", "--out", "WS/p.pt"], "--gamma: must be below 1"),
    "fleet --execution unknown": (["fleet", "--policy", "WS/policy.pt", "--execution", "pibt"], "invalid choice"),
    "fleet --execution, single-AGV policy": (["fleet", "--policy", "WS/policy.pt", "--execution", "shield",
                                              "--json", "WS/f.json"], "not a fleet policy"),
    "bench fleet --execution unknown": (["bench", "fleet", "--suite", "pogema-warehouse", "--policy", "WS/policy.pt",
                                         "--execution", "shield,pibt", "--no-replay"], "--execution shield,pibt"),
    "bench fleet --execution without a policy": (["bench", "fleet", "--suite", "pogema-warehouse", "--execution",
                                                  "shield", "--no-replay"], "--execution needs --policy"),
    "fleet --record under a file": (["fleet", "--world", "mujoco", "--record", "WS/afile/f.mcap"], "is a file"),
    "export --onnx over the policy": (["export", "--policy", "WS/policy.pt", "--onnx", "WS/policy.pt"],
                                      "writing it would destroy that file"),
    "export: missing policy": (["export", "--policy", "WS/none.pt", "--onnx", "WS/q.onnx"], "no such file"),
    "export: not a policy": (["export", "--policy", "WS/bad.txt", "--onnx", "WS/q.onnx"], "not a policy"),
    "train --seeds bad list": (["train", "--seeds", "3-x", "--out", "WS/run"], "expected seeds such as 0-9"),
    "train --seeds repeated": (["train", "--seeds", "0,0", "--out", "WS/run"], "distinct"),
    "train --seeds with --seed": (["train", "--seeds", "0-2", "--seed", "4", "--out", "WS/run"],
                                  "--seed and --seeds exclude each other"),
    "train --seeds with --record": (["train", "--seeds", "0-2", "--record", "WS/r.mcap", "--out", "WS/run"],
                                    "--record logs a single run"),
    "train --envs 0": (["train", "--envs", "0", "--out", "WS/run"], "--envs"),
    "train --envs with --record": (["train", "--envs", "2", "--record", "WS/r.mcap", "--out", "WS/run"],
                                   "--record logs a run on one env"),
    # ---- outputs that are a run folder's own files
    "train --record is the run's policy.pt": (["train", "--out", "WS/run", "--record", "WS/run/policy.pt"],
                                              "is the policy.pt of --out"),
    "train --resume --record is the run's state.pt": (["train", "--out", "WS/goodrun", "--resume", "--record",
                                                       "WS/goodrun/state.pt"], "is the state.pt of --out"),
    "train --record is the run's metrics.csv": (["train", "--out", "WS/run", "--record", "WS/run/metrics.csv"],
                                                "is the metrics.csv of --out"),
    "train --record inside the run's tb/": (["train", "--out", "WS/run", "--record", "WS/run/tb/x.mcap"],
                                            "is the tb of --out"),
    "train --record is the run's lock": (["train", "--out", "WS/run", "--record", "WS/run/.agv.lock"], ".agv.lock"),
    "train --map is the run's config.json": (["train", "--out", "WS/goodrun", "--force", "--map",
                                              "WS/goodrun/config.json"], "is the config.json of --out"),
    # ---- resuming a run: the whole folder checked first, settings that differ refused
    "train --resume: a damaged metrics row": (["train", "--out", "WS/badrow", "--resume"], "line 3 is damaged"),
    "train --resume: metrics.csv cut short": (["train", "--out", "WS/cutrows", "--resume"], "the file was cut"),
    "train --resume: metrics.csv without header": (["train", "--out", "WS/noheader", "--resume"],
                                                   "line 1 is not the metrics header"),
    "train --resume: metrics.csv missing": (["train", "--out", "WS/nometrics", "--resume"], "metrics.csv is missing"),
    "train --resume: metrics.csv not text": (["train", "--out", "WS/binarymetrics", "--resume"], "not text"),
    "train --resume: config.json not JSON": (["train", "--out", "WS/badconfig", "--resume"],
                                             "not a run configuration"),
    "train --resume: state.pt damaged": (["train", "--out", "WS/badstate", "--resume"], "not a policy checkpoint"),
    "train --resume --algo differs": (["train", "--out", "WS/goodrun", "--resume", "--algo", "dqn"],
                                      "--algo dqn differs from its --algo bper"),
    "train --resume --map differs": (["train", "--out", "WS/goodrun", "--resume", "--map", "paper-30"],
                                     "--map paper-30 differs from its --map paper-10"),
    "train --resume --cell-size differs": (["train", "--out", "WS/goodrun", "--resume", "--cell-size", "2"],
                                           "--map paper-10@2 differs"),
    "train --resume --seed differs": (["train", "--out", "WS/goodrun", "--resume", "--seed", "7"],
                                      "--seed 7 differs from its --seed 0"),
    "train --resume --task differs": (["train", "--out", "WS/goodrun", "--resume", "--task", "random"],
                                      "--task random differs"),
    "train --resume --envs differs": (["train", "--out", "WS/goodrun", "--resume", "--envs", "2"],
                                      "--envs 2 differs"),
    "train --resume --checkpoint-every differs": (["train", "--out", "WS/goodrun", "--resume", "--checkpoint-every",
                                                   "9"], "--checkpoint-every 9 differs"),
    "train --resume --set differs": (["train", "--out", "WS/goodrun", "--resume", "--set", "lr=0.5"],
                                     "--set learner.lr=0.5 differs from its --set learner.lr=0.001"),
    "train --resume --mdp differs": (["train", "--out", "WS/goodrun", "--resume", "--mdp", "max_steps=12"],
                                     "--set mdp.max_steps=12 differs from its --set mdp.max_steps=30"),
    "train --resume abbreviated --alg differs": (["train", "--out", "WS/goodrun", "--resume", "--alg=ddqn"],
                                                 "--algo ddqn differs"),
    "train --resume fewer episodes": (["train", "--out", "WS/goodrun", "--resume", "--episodes", "2"],
                                      "fewer than the 3 episodes"),
    # ---- bounds
    "train --seeds 0-100000": (["train", "--seeds", "0-100000", "--out", "WS/run"], "at most 1000 seeds"),
    "train --seeds with a huge range": (["train", "--seeds", "0-999999999999999", "--out", "WS/run"],
                                        "at most 1000 seeds"),
    "train --seeds beyond 2^32": (["train", "--seeds", "4294967296", "--out", "WS/run"], "at most 4294967295"),
    "train --seed beyond 2^32": (["train", "--seed", "99999999999999999999", "--out", "WS/run"],
                                 "--seed: must be at most 4294967295"),
    "eval --seed beyond 2^32": (["eval", "--policy", "WS/policy.pt", "--seed", "4294967296"], "must be at most"),
    "fleet --seed beyond 2^32": (["fleet", "--seed", "4294967296"], "must be at most"),
    # ---- a fleet policy on a single AGV
    "eval: a fleet policy on the grid": (["eval", "--policy", "WS/fleet.pt", "--record", "WS/e.mcap"],
                                         "takes 31-D observations and an AGV on paper-10 gives 6-D; a fleet policy"),
    "transfer: a fleet policy": (["transfer", "--policy", "WS/fleet.pt", "--record", "WS/t.mcap"], "a fleet policy"),
    "render: a fleet policy": (["render", "--policy", "WS/fleet.pt", "--out", "WS/v.mp4"], "a fleet policy"),
    # ---- maps the generator or the physical world cannot make
    "map show: warehouse blocks larger than the map": (["map", "show", "warehouse:5x5:9x9:1:2"],
                                                       "needs a map of at least 15x11, got 5x5"),
    "train: warehouse blocks larger than the map": (["train", "--map", "warehouse:5x5:9x9:1:2", "--out", "WS/run"],
                                                    "needs a map of at least"),
    "map generate: warehouse blocks larger than the map": (["map", "generate", "--kind", "warehouse", "--size",
                                                            "5x5", "--block", "9x9", "--out", "WS/m.txt"],
                                                           "needs a map of at least"),
    "map mjcf: cells beyond the rangefinders": (["map", "mjcf", "paper-10@100", "--out", "WS/w.xml"],
                                                "cells must be under 8.18 m"),
    "map mjcf: cells too small": (["map", "mjcf", "paper-10@0.5", "--out", "WS/w.xml"], "at least 0.68 m"),
    "map mjcf: a map file's small cells": (["map", "mjcf", "WS/small.txt", "--out", "WS/w.xml"], "at least 0.68 m"),
    "--cell-size below the AGV": (["eval", "--policy", "WS/policy.pt", "--world", "mujoco", "--cell-size", "0.6"],
                                  "the MuJoCo world needs at least 0.68 m"),
    "train --world mujoco: small cells, no run folder": (["train", "--world", "mujoco", "--map", "paper-10@0.5",
                                                          "--out", "WS/run", "--record", "WS/r.mcap"],
                                                         "at least 0.68 m"),
    "eval --world mujoco: small cells in the file, no log": (["eval", "--policy", "WS/policy.pt", "--world",
                                                              "mujoco", "--map", "WS/small.txt", "--record",
                                                              "WS/e.mcap"], "small.txt: cell size 0.5 m is too small"),
    "render: small cells, no video": (["render", "--policy", "optimal", "--map", "paper-10@0.5", "--out",
                                       "WS/v.mp4", "--record", "WS/v.mcap"], "at least 0.68 m"),
    "transfer: small cells, no log": (["transfer", "--policy", "WS/policy.pt", "--map", "WS/small.txt", "--record",
                                       "WS/t.mcap"], "at least 0.68 m"),
    "fleet --world mujoco: small cells, no log": (["fleet", "--world", "mujoco", "--map", "paper-10@0.5", "--agvs",
                                                   "2", "--record", "WS/f.mcap"], "at least 0.68 m"),
    "demo: small cells, no run": (["demo", "--map", "paper-10@0.5", "--out", "WS/demo"], "at least 0.68 m"),
    "train --world mujoco: cells beyond the rangefinders": (["train", "--world", "mujoco", "--map", "paper-10@9",
                                                             "--out", "WS/run"], "cells must be under 8.18 m"),
}


@pytest.mark.parametrize("argv, needle", list(CASES.values()), ids=list(CASES))
def test_refused_with_one_line_and_nothing_written(argv, needle, case_dir, log, capsys):
    log_before = log.read_bytes()
    before = snapshot(case_dir)
    code, out, err = run(capsys, expand(argv, case_dir, log))
    lines = err.strip().splitlines()
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0], lines[0]
    assert snapshot(case_dir) == before, "the refused command wrote or changed files"
    assert log.read_bytes() == log_before


def test_the_suite_covers_every_command():
    from agv_mujoco.cli import build_parser

    commands = set(build_parser()._subparsers._group_actions[0].choices)
    assert commands <= {argv[0] for argv, _ in CASES.values()}
    assert len(CASES) >= 180
