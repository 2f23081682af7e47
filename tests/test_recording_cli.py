"""`agv inspect`: summary, one episode, CSV, --check, --salvage, and the one-line errors."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest
from cli_helpers import agv as run
from hypothesis import given, settings
from hypothesis import strategies as st
from recording_helpers import record_run

from agv_mujoco.cli import main
from agv_mujoco.recording import LogScan
from agv_mujoco.recording.inspection import episode_steps


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "run.mcap"
    return path, record_run(path, episodes=2, max_steps=20)


def test_summary_lists_channels_and_episodes(log, capsys):
    code, out, _ = run(capsys, "inspect", str(log[0]))
    assert code == 0 and "complete" in out and "metadata: run, versions, config, seeds" in out
    assert "/tf          foxglove.FrameTransform   protobuf" in out
    assert "episodes: 2" in out and out.count("     20  ") >= 2  # steps column of both capped episodes


def test_episode_prints_every_step(log, capsys):
    code, out, _ = run(capsys, "inspect", str(log[0]), "--episode", "1")
    lines = out.splitlines()
    assert code == 0 and lines[0].split()[:3] == ["step", "cell", "action"]
    assert len(lines) == 1 + 20 + 1 and lines[-1].startswith("episode 1: return")
    code, _, err = run(capsys, "inspect", str(log[0]), "--episode", "7")
    assert code == 2 and err.strip() == f"agv inspect: episode 7 is not in {log[0]} (recorded: 0..1)"


def test_csv_has_one_row_per_step(log, tmp_path, capsys):
    out_csv = tmp_path / "steps.csv"
    code, out, _ = run(capsys, "inspect", str(log[0]), "--csv", str(out_csv))
    rows = list(csv.DictReader(out_csv.open()))
    assert code == 0 and out.strip() == f"wrote {out_csv}: 40 steps" and len(rows) == 40
    assert [float(rows[0][f"q_{i}"]) for i in range(4)] == pytest.approx(log[1][0]["q"])
    assert rows[-1]["episode"] == "1" and rows[-1]["truncated"] == "True"


def test_check_and_salvage_a_truncated_file(log, tmp_path, capsys):
    assert run(capsys, "inspect", str(log[0]), "--check")[:2] == (0, f"{log[0]}: ok\n")
    cut = tmp_path / "cut.mcap"
    data = log[0].read_bytes()
    cut.write_bytes(data[: len(data) - 200])
    code, out, _ = run(capsys, "inspect", str(cut), "--check")
    assert code == 1 and "problem: truncated" in out
    code, out, _ = run(capsys, "inspect", str(cut))
    assert code == 0 and "TRUNCATED" in out
    saved = tmp_path / "saved.mcap"
    code, out, _ = run(capsys, "inspect", str(cut), "--salvage", str(saved))
    assert code == 0 and "recovered" in out and "2 complete episodes" in out
    assert run(capsys, "inspect", str(saved), "--check")[0] == 0


@pytest.mark.parametrize(("make", "needle"), [
    (lambda p: p.write_text("not a log\n"), "is not an MCAP file"),
    (lambda p: p.write_bytes(b""), "is not an MCAP file"),
    (lambda p: None, "no such file"),
    (lambda p: p.mkdir(), "is a directory"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, make, needle):
    path = tmp_path / "x.mcap"
    make(path)
    for extra in ([], ["--check"], ["--salvage", str(tmp_path / "out.mcap")], ["--csv", str(tmp_path / "o.csv")]):
        code, _, err = run(capsys, "inspect", str(path), *extra)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_actions_are_exclusive(log, capsys):
    code, _, err = run(capsys, "inspect", str(log[0]), "--check", "--csv", "x.csv")
    assert code == 2 and "not allowed with" in err


def test_record_flag_gives_a_recorder_with_the_run_metadata(tmp_path):
    import argparse

    from agv_mujoco.recording.cli_support import add_record_argument, record_observers

    parser = argparse.ArgumentParser()
    parser.add_argument("command")
    add_record_argument(parser)
    assert record_observers(parser.parse_args(["train"])) == []
    with pytest.raises(ValueError, match="is a directory"):
        record_observers(parser.parse_args(["train", "--record", str(tmp_path)]))
    path = tmp_path / "sub" / "run.mcap"
    (recorder,) = record_observers(parser.parse_args(["train", "--record", str(path)]), seeds={"seed": 3})
    recorder.close()
    metadata = {m.name: m.metadata for m in LogScan(path).metadata()}
    assert metadata["run"]["command"] == "agv train" and metadata["seeds"] == {"seed": "3"}


@pytest.mark.slow
def test_train_and_eval_record_their_runs(tmp_path, capsys):
    # Real processes: training switches the FPU to flush-to-zero (TensorBoard's stack), which hypothesis refuses.
    train_log, eval_log = tmp_path / "train.mcap", tmp_path / "eval.mcap"
    for argv in (["train", "--episodes", "3", "--out", str(tmp_path / "run"), "--no-progress", "--set",
                  "mdp.max_steps=30", "--record", str(train_log)],
                 ["eval", "--policy", str(tmp_path / "run" / "policy.pt"), "--tasks", "2", "--record", str(eval_log)]):
        done = subprocess.run([sys.executable, "-m", "agv_mujoco", *argv], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
    for log, command, episodes in ((train_log, "agv train", 3), (eval_log, "agv eval", 2)):
        code, out, _ = run(capsys, "inspect", str(log))
        assert code == 0 and f"episodes: {episodes}," in out
        assert {m.name: m.metadata for m in LogScan(log).metadata()}["run"]["command"] == command
    first = next(episode_steps(train_log, 0))
    assert len(first["q_values"]) == 4 and first["epsilon"] is not None  # training records what the agent saw


@settings(max_examples=15, deadline=None)
@given(flips=st.lists(st.integers(0, 10**6), min_size=1, max_size=4), cut=st.integers(0, 10**6))
def test_a_mangled_file_never_gives_a_traceback(log, tmp_path_factory, flips, cut):
    data = bytearray(log[0].read_bytes())
    for flip in flips:
        data[8 + flip * (len(data) - 9) // 10**6] ^= 0x5A
    folder = tmp_path_factory.mktemp("mangled")
    path = folder / "m.mcap"
    path.write_bytes(bytes(data[: 8 + cut * (len(data) - 8) // 10**6]))
    for extra in ([], ["--check"], ["--episode", "0"], ["--salvage", str(folder / "s.mcap")]):
        try:
            code = main(["inspect", str(path), *extra])
        except SystemExit as exc:
            code = exc.code
        assert code in (0, 1, 2)


def test_a_chunk_whose_data_length_runs_past_the_file_is_reported_not_allocated(log, tmp_path, capsys):
    """A damaged length *inside* a chunk (its records' byte count, which the mcap reader's record-size limit does
    not bound) once made inspection try to allocate 386 GB: now it is a file that ends inside a record."""
    data = bytearray(log[0].read_bytes())
    start = _first_chunk_offset(data)
    compression_length = int.from_bytes(data[start + 37:start + 41], "little")
    length_at = start + 41 + compression_length  # opcode, length, 3 x u64 times/size, u32 crc, compression string
    data[length_at:length_at + 8] = (386_547_063_367).to_bytes(8, "little")
    path = tmp_path / "long.mcap"
    path.write_bytes(bytes(data))
    code, out, err = run(capsys, "inspect", str(path), "--check")
    assert code == 1 and "ends inside a record" in out + err


def _first_chunk_offset(data: bytearray) -> int:
    """Byte offset of the first Chunk record (opcode 0x06), walking records from the magic."""
    at = 8
    while data[at] != 0x06:
        at += 9 + int.from_bytes(data[at + 1:at + 9], "little")
    return at
