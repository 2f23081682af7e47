"""One writer per run folder: a second `agv train` on the same ``--out`` refuses instead of interleaving files.

The lock is a file created with O_EXCL holding the owner's pid.  A lock whose process is gone (a SIGKILL leaves its
file behind) is taken over, so a killed run can be resumed without cleaning up by hand.  Within one process the lock
is re-entrant: the CLI takes it before opening its recorder and `training.train` takes it again.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from agv_mujoco.core.atomic import write_errors

LOCK_NAME = ".agv.lock"


class RunLocked(ValueError):
    """Another live process holds the run folder."""


def _owner(lock: Path) -> int | None:
    try:
        return int(lock.read_text().strip() or 0) or None
    except (FileNotFoundError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


@contextlib.contextmanager
def run_lock(folder: str | Path) -> Iterator[None]:
    """Hold ``folder/.agv.lock`` for the duration; raise `RunLocked` if another live process holds it."""
    folder = Path(folder)
    lock = folder / LOCK_NAME
    with write_errors(lock):
        folder.mkdir(parents=True, exist_ok=True)
    if _owner(lock) == os.getpid():
        yield  # taken already by this process (the CLI, before it opened its recorder)
        return
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            break
        except FileExistsError:
            owner = _owner(lock)
            if owner is not None and _alive(owner):
                raise RunLocked(f"{folder} is in use by another agv process (pid {owner}); wait for it or stop it"
                                ) from None
            lock.unlink(missing_ok=True)  # stale: its process died without cleaning up
    else:
        raise RunLocked(f"{folder}: could not take the lock {lock}")
    try:
        with write_errors(lock), os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
    except BaseException:
        lock.unlink(missing_ok=True)
        raise
    try:
        yield
    finally:
        if _owner(lock) == os.getpid():
            lock.unlink(missing_ok=True)
