"""Files that matter (policies, training state, reports, CSV, salvaged logs, maps) appear whole or not at all.

`atomic_write` writes to a hidden temporary file in the destination's own folder (same file system, so the final
`os.replace` is atomic), flushes it to disk, then renames it over the destination; an exception or a kill before the
rename leaves the old file untouched and, for exceptions, no temporary behind.  A SIGKILL can leave a
``.NAME.*.partial`` file, never a half-written NAME.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

PARTIAL_SUFFIX = ".partial"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()
"""What `open()` would have given the file; `mkstemp` creates it private (0600)."""


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", *, newline: str | None = None) -> Iterator[IO[Any]]:
    """``with atomic_write("policy.pt", "wb") as fh: torch.save(obj, fh)``: `path` is replaced only on success."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write writes whole files: mode 'w' or 'wb', not {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, temp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=PARTIAL_SUFFIX)
    try:
        os.chmod(temp, FILE_MODE)
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": newline})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_write(path) as fh:
        fh.write(text)


def atomic_write_json(path: str | Path, data: Any, indent: int | None = None) -> None:
    """`data` as JSON plus a newline."""
    atomic_write_text(path, json.dumps(data, indent=indent) + "\n")
