"""The one path every file the project writes goes through: whole files appear whole or not at all, and a disk that
fails (full, read-only, an I/O error) is one `WriteError` naming the file, whichever library was writing.

`atomic_write` writes to a hidden temporary file in the destination's own folder (same file system, so the final
`os.replace` is atomic), flushes it to disk, then renames it over the destination; an exception or a kill before the
rename leaves the old file untouched and, for exceptions, no temporary behind.  A SIGKILL can leave a
``.NAME.*.partial`` file, never a half-written NAME.

Files written as they grow (metrics.csv, an MCAP log, a video, TensorBoard's events) are written inside
``with write_errors(path):``.  Libraries report a failing disk their own way: torch as a RuntimeError ("unexpected
pos"), the Foxglove SDK as a RuntimeError ("I/O error from writing"), ffmpeg as a broken pipe, TensorBoard from its
writer thread.  So a library that writes through a Python file object gets a `GuardedFile`, which keeps the
`OSError` the operating system raised, and for one that writes on its own (ffmpeg) the disk itself is asked
(`disk_error`): either way the error becomes "cannot write PATH: No space left on device", and an exception that is
not the disk's fault goes on as it was.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from agv_mujoco.core import signals

DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EFBIG, errno.EACCES,
                         errno.EPERM, errno.ENOENT, errno.ENOTDIR, errno.EISDIR})
"""Errors an `OSError` raised while writing a file means the file's fault (its disk, its folder, its rights)."""
LOW_SPACE_BYTES = 1 << 20
"""Free space below which a writer that failed without saying why is taken to have filled the disk: every writer
here writes in pieces of at most ~1 MiB (an MCAP chunk, a video packet, a torch record)."""


class WriteError(OSError):
    """Writing `filename` failed because of the disk or the folder; ``str()`` is one line naming the file."""

    def __init__(self, path: str | Path, cause: OSError) -> None:
        super().__init__(cause.errno, cause.strerror or str(cause), str(path))

    def __str__(self) -> str:
        return f"cannot write {self.filename}: {self.strerror}"


@signals.callback_methods
class GuardedFile:
    """A binary file object for libraries that write through one (torch.save, the Foxglove SDK's MCAP writer): it
    writes as the file does and keeps the first `OSError` in `error`, since the library replaces it by its own.  A
    signal while the library calls any of its methods is held back (`signals.callback_methods`): raised in there,
    it would fail the library's write."""

    def __init__(self, raw: IO[bytes]) -> None:
        self._raw = raw
        self.error: OSError | None = None

    def _call(self, name: str, *args: Any) -> Any:
        try:
            return getattr(self._raw, name)(*args)
        except OSError as exc:
            self.error = self.error or exc
            raise

    def write(self, data: Any) -> int:
        return self._call("write", data)

    def flush(self) -> None:
        self._call("flush")

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        if offset == 0 and whence == os.SEEK_CUR:  # "where am I": `tell` answers without writing the buffer out,
            return self._raw.tell()  # which a buffered file's seek does (the MCAP writer asks before every record)
        return self._call("seek", offset, whence)

    def tell(self) -> int:
        return self._raw.tell()

    def close(self) -> None:
        self._call("close")

    def __getattr__(self, name: str) -> Any:  # readable(), writable(), closed... as the file answers
        return getattr(self._raw, name)


def disk_error(path: str | Path) -> OSError | None:
    """What is wrong with the disk `path` is on, asked after a writer failed without an `OSError`: a read-only file
    system, or (nearly) no free space; None when the disk looks fine."""
    folder = Path(path).absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        stats = os.statvfs(folder)
    except OSError as exc:
        return exc
    if stats.f_flag & os.ST_RDONLY:
        return OSError(errno.EROFS, os.strerror(errno.EROFS))
    if stats.f_bavail * stats.f_frsize < LOW_SPACE_BYTES:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return None


def as_write_error(path: str | Path, exc: BaseException, guard: GuardedFile | None = None) -> WriteError | None:
    """`exc`, raised while writing `path`, as a `WriteError` when the disk or the folder caused it, else None."""
    if isinstance(exc, WriteError):
        return exc
    if not isinstance(exc, Exception):
        return None  # a signal, an exit: not a write failure
    if guard is not None and guard.error is not None:
        return WriteError(path, guard.error)
    if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
        return WriteError(path, exc)
    cause = disk_error(path)
    return None if cause is None else WriteError(path, cause)


@contextlib.contextmanager
def write_errors(path: str | Path, guard: GuardedFile | None = None) -> Iterator[None]:
    """Inside the block, a failure of the disk or folder `path` is on is raised as one `WriteError` naming it."""
    try:
        yield
    except Exception as exc:
        error = as_write_error(path, exc, guard)
        if error is None or error is exc:
            raise
        raise error from None


def open_guarded(path: str | Path) -> GuardedFile:
    """`path` opened for writing (created or emptied) as a `GuardedFile`, its folder made first."""
    target = Path(path)
    with write_errors(target):
        target.parent.mkdir(parents=True, exist_ok=True)
        return GuardedFile(target.open("wb"))

PARTIAL_SUFFIX = ".partial"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()
"""What `open()` would have given the file; `mkstemp` creates it private (0600)."""


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", *, newline: str | None = None) -> Iterator[IO[Any]]:
    """``with atomic_write("policy.pt", "wb") as fh: torch.save(obj, fh)``: `path` is replaced only on success; a
    failing disk is a `WriteError` naming `path` (binary writes go through a `GuardedFile`)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write writes whole files: mode 'w' or 'wb', not {mode!r}")
    target = Path(path)
    with write_errors(target):
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, temp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=PARTIAL_SUFFIX)
    guard = None
    try:
        os.chmod(temp, FILE_MODE)
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": newline})) as fh:
            guard = GuardedFile(fh) if "b" in mode else None
            yield fh if guard is None else guard
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(temp, target)
    except BaseException as exc:
        error = as_write_error(target, exc, guard)  # asked before the temporary goes: it holds the space it took
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)
        if error is not None and error is not exc:
            raise error from None
        raise
    signals.raise_held()  # a signal while a library wrote through the guard: the file is whole, now stop


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_write(path) as fh:
        fh.write(text)


def atomic_write_json(path: str | Path, data: Any, indent: int | None = None) -> None:
    """`data` as JSON plus a newline."""
    atomic_write_text(path, json.dumps(data, indent=indent) + "\n")
