"""Ray for real: a local cluster started the way a user starts one (`ray start --head`, token authentication on),
the sweep sent to it with `agv sweep --ray ADDRESS`, and a worker killed in the middle of a run.

Every process the test starts is found again by the cluster's own token file (in each process's environment), so
teardown ends exactly those and nothing else on the machine.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import agv

from agv_mujoco.agents import load_policy
from agv_mujoco.cli.sweep_cmd import QUICK
from agv_mujoco.experiments.sweeps import RunSpec, execute, plan, run_ray

pytest.importorskip("ray")  # in the `test` extra; skipped only where someone installed the package without it


pytestmark = [pytest.mark.ray, pytest.mark.slow]

START_TIMEOUT_S = 90


@dataclass
class Cluster:
    address: str
    token: Path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _processes_with(token: Path, title: str = "") -> list[int]:
    """Our cluster's processes (their environment names our token file), optionally only those titled `title`."""
    marker = f"RAY_AUTH_TOKEN_PATH={token}".encode()
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if marker in (proc / "environ").read_bytes().split(b"\0") and title.encode() in (
                proc / "cmdline"
            ).read_bytes():
                pids.append(int(proc.name))
        except OSError:  # gone, or not ours
            continue
    return pids


def _session(head: subprocess.Popen) -> list[int]:
    """The processes of the head's session (`ray start` ran in a new one), wherever they were re-parented."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                fields = (proc / "stat").read_text().rsplit(")", 1)[1].split()  # from field 3, the state
                if fields[0] != "Z" and int(fields[3]) == head.pid:  # field 6: the session
                    pids.append(int(proc.name))
    return pids


def _end(token: Path, head: subprocess.Popen) -> None:
    """Stop the cluster: SIGTERM to each of its processes (the head's session, and any process carrying the
    cluster's token), SIGKILL to whatever still runs a few seconds later."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in {head.pid, *_session(head), *_processes_with(token)}:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + 5.0
        while (head.poll() is None or _session(head) or _processes_with(token)) and time.monotonic() < deadline:
            time.sleep(0.1)
        if head.poll() is not None and not _session(head) and not _processes_with(token):
            return


@pytest.fixture(scope="module")
def cluster():
    folder = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: Ray's socket paths must fit in 107 bytes
    token = folder / "auth_token"
    token.write_text(secrets.token_hex(32))
    previous = os.environ.get("RAY_AUTH_TOKEN_PATH")
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)  # the driver (this process) and the cluster share the token
    port = _free_port()
    ray_cli = shutil.which("ray", path=str(Path(sys.executable).parent)) or "ray"
    log = (folder / "head.log").open("w")
    head = subprocess.Popen(
        [ray_cli, "start", "--head", "--block", f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
         "--disable-usage-stats", f"--temp-dir={folder}", "--node-ip-address=127.0.0.1",
         "--object-store-memory=100000000"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while "Ray runtime started" not in (folder / "head.log").read_text():
            assert head.poll() is None, (folder / "head.log").read_text()
            assert time.monotonic() < deadline, "the Ray head did not start in time"
            time.sleep(0.2)
        yield Cluster(f"127.0.0.1:{port}", token)
    finally:
        _end(token, head)
        log.close()
        if previous is None:
            os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        else:
            os.environ["RAY_AUTH_TOKEN_PATH"] = previous
        shutil.rmtree(folder, ignore_errors=True)


def assert_same_run(a: Path, b: Path) -> None:
    """The same training and evaluation record: metrics and evaluation reports byte for byte, the same config (but
    for the folder it was written in: a Ray worker trains in a scratch folder), the same network (Q-values)."""
    names = {p.name for p in a.glob("eval-*.json")}
    assert names and names == {p.name for p in b.glob("eval-*.json")}
    for name in ["metrics.csv", *sorted(names)]:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    config_a, config_b = (json.loads((d / "config.json").read_text()) for d in (a, b))
    for config in (config_a, config_b):
        del config["out"]
    assert config_a == config_b
    pa, pb = load_policy(a / "policy.pt"), load_policy(b / "policy.pt")
    obs = np.random.default_rng(0).uniform(-1, 1, size=(64, pa.spec["obs_dim"])).astype(np.float32)
    np.testing.assert_array_equal(pa.q_values(obs), pb.q_values(obs))
    assert pa.tau == pb.tau


def test_a_sweep_on_a_ray_cluster_gives_the_local_results(cluster, tmp_path, capsys):
    argv = ["sweep", "--quick", "--algos", "bper", "dqn", "--maps", "paper-10", "--no-general", "--no-report",
            "--ray", cluster.address, "--out", str(tmp_path / "ray")]
    code, printed, err = agv(capsys, *argv)
    assert code == 0, err
    assert "2 runs, 0 finished already, 2 to run" in printed and printed.count("done paper-10") == 2
    specs = plan(["bper", "dqn"], ["paper-10"], general=False, **QUICK)
    for spec in specs:  # each run on its own here, as a Ray task trains it
        execute(spec, tmp_path / "local")
        assert_same_run(tmp_path / "ray" / spec.out, tmp_path / "local" / spec.out)
    code, printed, _ = agv(capsys, *argv)
    assert code == 0 and "2 runs, 2 finished already, 0 to run" in printed


def test_a_worker_killed_mid_run_loses_only_its_chunk(cluster, tmp_path):
    """The run goes as chunks of 3 episodes; once the first chunk is home the worker training the next one is
    killed (SIGKILL, as the OOM killer or a lost node would).  Ray re-runs that chunk from the files the driver
    holds, the run finishes, and its files are those of a run that was never interrupted."""
    spec = RunSpec("per", "paper-10", 0, 6, ("paper-10",), 2)
    metrics = tmp_path / "ray" / spec.out / "metrics.csv"
    killed: list[int] = []

    def kill_a_worker_after_the_first_chunk() -> None:
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            if metrics.exists() and len(metrics.read_text().splitlines()) >= 1 + 3:
                for pid in _processes_with(cluster.token, "ray::_execute_packed"):
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_worker_after_the_first_chunk)
    killer.start()
    reports: list[dict] = []
    run_ray([spec], tmp_path / "ray", cluster.address, reports.append, chunk_episodes=3)
    killer.join()
    assert killed, "no worker was running the run's second chunk"
    assert [r["spec"]["algo"] for r in reports] == ["per"]
    execute(spec, tmp_path / "local")
    assert_same_run(tmp_path / "ray" / spec.out, tmp_path / "local" / spec.out)


def test_a_fleet_benchmark_on_a_ray_cluster_gives_the_local_runs(cluster, tmp_path, capfd):
    """`agv bench fleet --ray`: every job a Ray task, the same runs.csv as the suite run here."""
    argv = ["bench", "fleet", "--suite", "movingai-warehouse", "--planner", "pibt,windowed-lns", "--agents", "12",
            "--seeds", "2", "--steps", "30"]
    code, _, err = agv(capfd, *argv, "--ray", cluster.address, "--out", str(tmp_path / "ray"))
    assert code == 0, err
    assert agv(capfd, *argv, "--out", str(tmp_path / "local"))[0] == 0
    assert (tmp_path / "ray" / "runs.csv").read_bytes() == (tmp_path / "local" / "runs.csv").read_bytes()
