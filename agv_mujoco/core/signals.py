"""One way SIGINT and SIGTERM stop a long command: as an exception that unwinds it, so every file it has open is
closed on the way out, and the process exits 130 or 143 (128 + the signal's number, as a shell reports it).

``with interruptible():`` turns both signals into `Interrupted` (a `KeyboardInterrupt`, so code that already
cleans up after Ctrl-C does so for SIGTERM too) for as long as it lasts; the `agv` command holds it around every
subcommand, and a recorder (`agv_mujoco.recording.McapRecorder`) holds it while its file is open, so a plain script
that records gets the same.  A signal whose disposition is SIG_IGN stays ignored (``nohup``, a shell's background
job).

``with deferred():`` holds the signal back instead: it is remembered (`pending`), the work reaches a point where it
can stop without losing anything (training: the end of the episode in flight, so the checkpoint it writes continues
bit for bit), and the signal is raised when the block ends, or earlier by `raise_pending`.  A second signal while
one is pending raises at once, so a user who presses Ctrl-C twice is never kept waiting.  Closing a file holds
signals back the same way, so a file is never left half closed by an impatient signal.

``@callback_methods`` marks a class whose methods a native library calls back into, such as the file object the
Foxglove SDK's MCAP writer writes its chunks through: an exception raised there fails the library's write, and the
library then refuses every later one (the log could not even be closed).  A signal whose handler runs while any of
those methods is on the stack is held back, and raised at the caller's next safe point, `raise_held`.  The stack is
asked, rather than a flag set inside the method, because Python runs a handler at the first instruction it can: a
signal that arrived while the native code ran is handled as the callback's frame starts, before any line of it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import CodeType, FrameType, FunctionType
from typing import Any, TypeVar

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `exit_code` is what the process should exit with (130, 143)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.kept: str | None = None
        """What the stopped work kept, for the one line that reports the stop ("state.pt at episode 12...")."""

    def message(self) -> str:
        return f"interrupted by {self.name}" + (f"; {self.kept}" if self.kept else "")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


class _State:
    installed = 0
    previous: dict[int, Any] = {}  # noqa: RUF012 - one process-wide record
    deferring = 0
    pending: int | None = None


_CALLBACKS: set[CodeType] = set()
"""The code of every method of a `callback_methods` class."""

Class = TypeVar("Class", bound=type)


def callback_methods(cls: Class) -> Class:
    """Class decorator: a signal that arrives while one of `cls`'s methods runs is held back (module doc)."""
    _CALLBACKS.update(value.__code__ for value in vars(cls).values() if isinstance(value, FunctionType))
    return cls


def _in_callback(frame: FrameType | None) -> bool:
    while frame is not None:
        if frame.f_code in _CALLBACKS:
            return True
        frame = frame.f_back
    return False


def _handle(signum: int, frame: FrameType | None) -> None:
    if _in_callback(frame):
        _State.pending = _State.pending or signum
        return
    if _State.deferring and _State.pending is None:
        _State.pending = signum
        return
    _State.pending = None
    raise Interrupted(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def install() -> None:
    """Start turning SIGINT and SIGTERM into `Interrupted` (counted: each `install` needs one `uninstall`)."""
    if not _main_thread():
        return
    if _State.installed == 0:
        _State.previous = {}
        for signum in SIGNALS:
            current = signal.getsignal(signum)
            if current is signal.SIG_IGN or current is None:
                continue  # ignored on purpose by whoever started us, or set from C: leave it alone
            _State.previous[signum] = signal.signal(signum, _handle)
    _State.installed += 1


def uninstall() -> None:
    if not _main_thread() or _State.installed == 0:
        return
    _State.installed -= 1
    if _State.installed == 0:
        for signum, previous in _State.previous.items():
            if signal.getsignal(signum) is _handle:
                signal.signal(signum, previous)
        _State.previous = {}


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """SIGINT and SIGTERM raise `Interrupted` inside the block."""
    install()
    try:
        yield
    finally:
        uninstall()


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold a signal back until the block ends (or `raise_pending`); a second one raises at once."""
    _State.deferring += 1
    try:
        yield
    finally:
        _State.deferring -= 1
    if not _State.deferring:
        raise_pending()


def raise_held() -> None:
    """Raise a signal held back inside a callback (`callback_methods`), now that an exception is safe; inside a
    `deferred` block it waits for the block's end, as any signal does there."""
    if not _State.deferring:
        raise_pending()


def pending() -> int | None:
    """The signal held back by `deferred`, if one arrived."""
    return _State.pending


def raise_pending() -> None:
    """Raise the held-back signal now, if there is one."""
    signum, _State.pending = _State.pending, None
    if signum is not None:
        raise Interrupted(signum)
