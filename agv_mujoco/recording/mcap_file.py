"""`McapFile`: an MCAP log written by the Foxglove SDK through the project's one write path
(`agv_mujoco.core.atomic`), shared by every recorder (a single AGV's `McapRecorder`, the fleet's recording).

The SDK writes through a `GuardedFile`, so a disk that fills or fails mid-run is one `WriteError` naming the log
(the SDK itself only says "I/O error from writing"), raised by whichever call wrote (a message that closed a chunk,
a flush, the close).  `close` finishes the file (summary section and index) with signals held back, so SIGINT or
SIGTERM never leave it half closed, and after a failed write it only releases the file: the write that failed has
said what went wrong, and the SDK refuses to write anything after it.

Both recording profiles write with ``disable_seeking`` (the same file, every chunk written whole), and the file
answers the SDK's position queries without writing its buffer out (`GuardedFile.seek`): a seekable writer wrote
each chunk's header, then its data, then seeked back to fill in its length, and Python's buffered file writes its
buffer to the OS at every seek, so an 8-episode physical run made ~430 calls and ~200 system calls for a file of
~400 kB, 3.6-4.4 ms of its recording cost (scripts/bench/bench_mcap.py); seekless, each chunk goes out once when
it closes, for about half of that.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import foxglove
from foxglove.mcap import MCAPWriteOptions

from agv_mujoco.core import signals
from agv_mujoco.core.atomic import WriteError, as_write_error, open_guarded

logging.getLogger("foxglove").addHandler(logging.NullHandler())
"""The SDK logs a failed write through Python's logging ("error logging message: McapError(Io(...))", once per
message after the first), which without a handler of the user's Python prints to stderr; the failure is raised as a
`WriteError` by the flush that follows, so the SDK's own lines would only repeat it.  A user who configures logging
still gets them."""


class McapFile:
    """An open MCAP file for `context`'s channels; `path` is replaced unless `overwrite` is False."""

    def __init__(self, path: str | Path, context: foxglove.Context, options: MCAPWriteOptions,
                 overwrite: bool = True) -> None:
        self.path = Path(path)
        if not overwrite and self.path.exists():
            raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(self.path))
        self._file = open_guarded(self.path)
        self._failed = False
        self.closed = False
        with self.errors():
            self.writer = foxglove.open_mcap(self._file, context=context, writer_options=options)

    def failure(self, exc: BaseException) -> WriteError | None:
        """`exc`, raised by a call that wrote to the file, as the `WriteError` naming the log when the disk caused
        it (the file is then failed: nothing more is written to it), else None."""
        error = as_write_error(self.path, exc, self._file)
        if error is not None:
            self._failed = True
        return error

    @property
    def failed(self) -> bool:
        """A write failed: raised here, or swallowed by the SDK (a message that closed a chunk on a full disk only
        logs "error logging message"), in which case the next call through `errors` raises it."""
        return self._failed or self._file.error is not None

    @contextlib.contextmanager
    def errors(self) -> Iterator[None]:
        """Around any call that may write to the file: a disk failure becomes a `WriteError` naming the log, also
        one the SDK only logged; a signal that arrived while the SDK wrote through the file is raised after it."""
        try:
            yield
        except Exception as exc:
            error = self.failure(exc)
            if error is None or error is exc:
                raise
            raise error from None
        if self._file.error is not None and not self._failed:
            self._failed = True
            raise WriteError(self.path, self._file.error)
        signals.raise_held()

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS: what is written so far survives a SIGKILL."""
        if not self.closed and not self._failed:
            with self.errors():
                self.writer.flush()

    def attach(self, **attachment: Any) -> None:
        with self.errors():
            self.writer.attach(**attachment)
            self._file.flush()

    def write_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """A metadata record, handed to the OS at once, as attachments are: they are a log's first and rarest
        writes, so a disk that cannot take the log fails there, before the run's first episode (messages reach the
        OS when a chunk closes, `flush`, or the file's buffer fills)."""
        with self.errors():
            self.writer.write_metadata(name, dict(values))
            self._file.flush()

    def close(self) -> None:
        """Finish the file; safe to call twice."""
        if self.closed:
            return
        self.closed = True
        with signals.deferred():
            try:
                if self._failed:  # raised already: only release the file
                    with contextlib.suppress(Exception):
                        self.writer.close()
                else:
                    with self.errors():
                        self.writer.close()
                        self._file.close()
            finally:
                with contextlib.suppress(OSError):
                    self._file.close()
