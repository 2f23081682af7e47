"""A peer that is another git revision of this project, run in a process of its own beside the benchmark, so that a
speed-up over the old code is measured on the same machine, in the same rounds, rather than recalled.

The revision's `agv_mujoco` is exported with `git archive` to a temporary folder that goes first on a fresh
interpreter's PYTHONPATH (before the installed package), and `scripts/bench/` goes after it, so the peer's code may
reuse a benchmark's own measuring function with the old package underneath (only API both revisions have).  The
peer's code is a `paired.serve` loop: one JSON request per round, one JSON answer with its own timing.  It runs on
the same interpreter and packages as the benchmark: its versions are this side's with the revision's name.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from paired import REPO, Worker


class RevisionWorker(Worker):
    """`code` (a `paired.serve` loop) running with revision `ref`'s package; `ValueError` when `ref` cannot be
    exported."""

    def __init__(self, ref: str, code: str) -> None:
        self._folder = tempfile.TemporaryDirectory()
        tmp = self._folder.name
        archive = Path(tmp) / "peer.tar"
        done = subprocess.run(["git", "-C", str(REPO), "archive", "-o", str(archive), ref, "agv_mujoco"],
                              capture_output=True, text=True)
        if done.returncode != 0:
            self._folder.cleanup()
            raise ValueError(f"peer {ref}: cannot export it ({done.stderr.strip()})")
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter="data")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([tmp, str(Path(__file__).resolve().parent)])}
        super().__init__([sys.executable, "-c", code], env=env, cwd=tmp)

    def close(self) -> None:
        super().close()
        self._folder.cleanup()
