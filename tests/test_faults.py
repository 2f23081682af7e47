"""The fault-injection suite, part one, in-process and fast: the one signal path (`agv_mujoco.core.signals`) and the
one write path (`agv_mujoco.core.atomic`), each made to fail on purpose.

Disk faults come from an `OSError`-raising shim (a file object whose writes fail with the errno a real disk gives)
and from ``/dev/full``, the kernel's always-full device, which any user can write to: a log recorded through a link
to it fails exactly as on a full disk.  `tests/test_faults_commands.py` runs whole commands under real signals and a
small real file system.
"""

from __future__ import annotations

import errno
import io
import os
import signal
from pathlib import Path

import pytest
from cli_helpers import one_line
from cli_helpers import run_cli as run

from agv_mujoco.core import signals
from agv_mujoco.core.atomic import GuardedFile, WriteError, atomic_write, open_guarded, write_errors

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "policies" / "bper-paper10.pt"


# ---- signals


@pytest.fixture
def handlers():
    """The signal path installed as a command installs it, from the default dispositions: a shell starts a
    background job (``pytest &``) with SIGINT ignored, which `signals.install` keeps ignored on purpose (the test
    below), and these tests send SIGINT."""
    previous = {sig: signal.signal(sig, signal.SIG_DFL) for sig in (signal.SIGINT, signal.SIGTERM)}
    signals.install()
    try:
        yield
    finally:
        signals.uninstall()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sigint_and_sigterm_unwind_as_interrupted_with_the_shells_exit_status(sig, code, handlers):
    with pytest.raises(signals.Interrupted) as caught:
        os.kill(os.getpid(), sig)
        signal.sigtimedwait([], 0.1)  # let the handler run
    assert caught.value.exit_code == code and isinstance(caught.value, KeyboardInterrupt)


def test_a_deferred_signal_waits_for_the_end_of_the_block_and_a_second_one_does_not(handlers):
    done = []
    with pytest.raises(signals.Interrupted), signals.deferred():
        os.kill(os.getpid(), signal.SIGTERM)
        assert signals.pending() == signal.SIGTERM
        done.append("the work in flight finished")
    assert done and signals.pending() is None
    with pytest.raises(signals.Interrupted), signals.deferred():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)  # impatient: raised at once
        pytest.fail("the second signal did not interrupt")
    assert signals.pending() is None


def test_handlers_are_restored_and_an_ignored_signal_stays_ignored():
    before = signal.getsignal(signal.SIGTERM)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with signals.interruptible():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) is not before
        assert signal.getsignal(signal.SIGTERM) is before
    finally:
        signal.signal(signal.SIGINT, previous)


# ---- the write path


class FailingFile(io.RawIOBase):
    """A shim for a disk that fails: every write raises `OSError(code)` once `budget` bytes are written."""

    def __init__(self, code: int, budget: int = 0) -> None:
        self.code, self.budget, self.position = code, budget, 0

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        self.position = offset if whence == os.SEEK_SET else self.position + offset
        return self.position

    def tell(self) -> int:
        return self.position

    def write(self, data) -> int:
        if len(data) > self.budget:
            raise OSError(self.code, os.strerror(self.code))
        self.budget -= len(data)
        self.position += len(data)
        return len(data)


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EIO, errno.EROFS])
def test_torch_save_on_a_failing_disk_is_one_write_error_naming_the_file(code):
    """torch replaces the OSError by its own RuntimeError ("unexpected pos"); the guarded file keeps it."""
    import torch

    guard = GuardedFile(FailingFile(code, budget=100))
    with pytest.raises(WriteError) as caught, write_errors("runs/p10/state.pt", guard):
        torch.save({"w": torch.zeros(10_000)}, guard)
    assert str(caught.value) == f"cannot write runs/p10/state.pt: {os.strerror(code)}"


def test_a_guarded_files_position_query_leaves_its_buffer_unwritten_and_a_seek_still_moves(tmp_path):
    """The MCAP writer asks where it is before every record: `tell` answers from the buffer, where a buffered file's
    seek would first write the buffer to the OS."""
    path = tmp_path / "log.bin"
    guard = open_guarded(path)
    guard.write(b"header")
    assert guard.seek(0, os.SEEK_CUR) == 6 and path.stat().st_size == 0
    guard.seek(0)
    guard.write(b"H")
    guard.close()
    assert path.read_bytes() == b"Header"


def test_an_atomic_write_that_fails_to_reach_the_disk_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "policy.pt"
    target.write_bytes(b"the good policy")

    def no_space(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(WriteError, match=f"cannot write {target}: No space left on device"), \
            atomic_write(target, "wb") as fh:
        fh.write(b"a new one")
    assert target.read_bytes() == b"the good policy" and sorted(p.name for p in tmp_path.iterdir()) == ["policy.pt"]


def test_an_error_that_is_not_the_disks_goes_on_as_it_was(tmp_path):
    with pytest.raises(ZeroDivisionError), write_errors(tmp_path / "x"):
        1 / 0  # noqa: B018


@pytest.fixture
def full_disk_link(tmp_path) -> Path:
    """A file name that behaves as a file on a full disk: a link to /dev/full."""
    if not os.access("/dev/full", os.W_OK):
        pytest.skip("/dev/full is not available")
    link = tmp_path / "full.mcap"
    link.symlink_to("/dev/full")
    return link


def test_a_log_on_a_full_disk_is_one_line_naming_it(full_disk_link, tmp_path, capsys):
    report = tmp_path / "eval.json"
    code, _, err = run(capsys, ["eval", "--policy", str(SHIPPED), "--tasks", "3", "--record", str(full_disk_link),
                                "--json", str(report), "--no-progress"])
    assert code == 2 and one_line(err) == f"agv eval: cannot write {full_disk_link}: No space left on device"
    assert not report.exists()


def test_the_recorder_library_raises_the_write_error_too(full_disk_link):
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.recording import RecordingWrapper

    with pytest.raises(WriteError, match=f"cannot write {full_disk_link}: No space left on device"):
        RecordingWrapper(AGVEnv("paper-10"), full_disk_link)  # its metadata is the first write


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EIO])
def test_a_log_whose_disk_fails_mid_run_is_one_line_and_the_report_is_not_written(code, tmp_path, capsys,
                                                                                  monkeypatch):
    """The disk fails after the first 20 kB of the log, inside the SDK's write of a chunk."""
    from agv_mujoco.recording import mcap_file

    monkeypatch.setattr(mcap_file, "open_guarded", lambda path: GuardedFile(FailingFile(code, budget=20_000)))
    log, report = tmp_path / "e.mcap", tmp_path / "e.json"
    code_, _, err = run(capsys, ["eval", "--policy", str(SHIPPED), "--tasks", "50", "--task", "random", "--record",
                                 str(log), "--json", str(report), "--no-progress"])
    assert code_ == 2 and one_line(err) == f"agv eval: cannot write {log}: {os.strerror(code)}"
    assert not report.exists()


@pytest.mark.ray
def test_ray_at_an_address_nobody_serves_is_one_line(tmp_path, capfd):
    """Ray's own "Connecting to existing Ray cluster" line is kept from the terminal; the error is one line."""
    from agv_mujoco.experiments.sweeps import RayUnavailable, RunSpec, run_ray

    with pytest.raises(RayUnavailable, match=r"^--ray 127\.0\.0\.1:1: ") as caught:
        run_ray([RunSpec("bper", "paper-10", 1, 2, ("paper-10",), 2)], tmp_path / "ray", "127.0.0.1:1")
    assert "\n" not in str(caught.value) and capfd.readouterr().err == ""


def test_a_write_the_sdk_only_logs_is_raised_by_the_next_flush_and_prints_nothing(tmp_path, monkeypatch, capfd):
    """A message that closes a chunk on a full disk does not raise in the Foxglove SDK: it logs "error logging
    message" and drops the message; the next flush (an episode's end) raises the WriteError, and the SDK's lines
    never reach the terminal."""
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    from agv_mujoco.recording import mcap_file

    monkeypatch.setattr(mcap_file, "open_guarded", lambda path: GuardedFile(FailingFile(errno.ENOSPC, 50_000)))
    context = foxglove.Context()
    log = mcap_file.McapFile(tmp_path / "run.mcap", context, MCAPWriteOptions(chunk_size=4096))
    channel = foxglove.Channel("/x", message_encoding="json", context=context)
    for i in range(500):  # ~500 kB that do not compress: the disk is full after 50
        channel.log(b'{"x": "%s"}' % os.urandom(500).hex().encode(), log_time=i)
    assert log.failed
    with pytest.raises(WriteError, match="No space left on device"):
        log.flush()
    log.close()  # after the error only releases the file
    assert capfd.readouterr().err == ""


class SignalledFile(io.BytesIO):
    """A file that sends this process `sig` from inside its first write, or its first position query (`where`):
    the moments the Foxglove SDK calls the file object, where a Ctrl-C used to fail the SDK's write and every write
    after it.  The position query is asked before every record, so most signals that arrive while the SDK runs are
    handled there, as the query's frame starts."""

    def __init__(self, sig: int, where: str = "write") -> None:
        super().__init__()
        self.sig, self.where, self.sent = sig, where, False

    def _send(self, here: str) -> None:
        if here == self.where and not self.sent:
            self.sent = True
            os.kill(os.getpid(), self.sig)

    def write(self, data) -> int:
        self._send("write")
        return super().write(data)

    def tell(self) -> int:
        self._send("tell")
        return super().tell()

    def close(self) -> None:  # keep the bytes readable after the SDK closes the file
        pass


@pytest.mark.parametrize("where", ["write", "tell"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_sdk_writes_a_chunk_is_raised_after_it_and_the_log_closes_whole(sig, where, monkeypatch,
                                                                                          tmp_path, handlers):
    import foxglove
    from foxglove.mcap import MCAPWriteOptions
    from mcap.reader import make_reader

    from agv_mujoco.recording import mcap_file

    raw = SignalledFile(sig, where)
    monkeypatch.setattr(mcap_file, "open_guarded", lambda path: GuardedFile(raw))
    context = foxglove.Context()
    log = mcap_file.McapFile(tmp_path / "run.mcap", context, MCAPWriteOptions(chunk_size=1024))
    channel = foxglove.Channel("/x", message_encoding="json", context=context)
    with pytest.raises(signals.Interrupted) as caught:
        for i in range(200):
            with log.errors():  # the safe point after each write, as the recorders have
                channel.log(b'{"x": %d}' % i, log_time=i)
        pytest.fail("the signal was never raised")
    assert raw.sent and caught.value.signum == sig and not log.failed
    log.close()
    written = list(make_reader(io.BytesIO(raw.getvalue())).iter_messages())
    assert [message.log_time for _, _, message in written] == list(range(len(written))) and written


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_a_video_frame_is_written_leaves_a_whole_video(sig, tmp_path, handlers):
    """imageio-ffmpeg kills ffmpeg when an exception reaches it inside a frame write, and the mp4 then has no index:
    the writer holds the signal back until the frame is in, so the run stops with every frame it wrote readable.
    Frames of noise are slow to encode, so the signal, sent 0.3 s in, almost always lands inside a write."""
    import threading

    import imageio.v3 as iio
    import numpy as np

    from agv_mujoco.runs.rendering import VideoWriter

    path = tmp_path / "run.mp4"
    writer = VideoWriter(path, 25)
    frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    threading.Timer(0.3, os.kill, (os.getpid(), sig)).start()
    with pytest.raises(signals.Interrupted):
        for _ in range(10_000):
            writer.write(frame)
    writer.close(keep=True)
    assert sum(1 for _ in iio.imiter(path)) == writer.frames > 0
