"""Run a measurement in another git revision of this project: the peer of a benchmark that compares the code with
an older version of itself in one run, so that a speed-up is measured on the same machine at the same time rather
than recalled.

The revision's `agv_mujoco` is exported with `git archive` to a temporary folder that goes first on a fresh
interpreter's PYTHONPATH (before the installed package), and `scripts/bench/` goes after it, so the peer's code may
reuse a benchmark's own measuring function with the old package underneath (only API both revisions have).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run_in_revision(ref: str, code: str, stdin: str = "") -> str | None:
    """The last line `code` prints when run with revision `ref`'s package, or None (the reason on stderr) when the
    revision cannot be exported or the run fails."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "peer.tar"
        done = subprocess.run(["git", "-C", str(REPO), "archive", "-o", str(archive), ref, "agv_mujoco"],
                              capture_output=True, text=True)
        if done.returncode != 0:
            print(f"peer {ref}: cannot export ({done.stderr.strip()})", file=sys.stderr)
            return None
        with tarfile.open(archive) as tar:
            tar.extractall(tmp, filter="data")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([tmp, str(Path(__file__).resolve().parent)])}
        out = subprocess.run([sys.executable, "-c", code], input=stdin, capture_output=True, text=True, env=env,
                             cwd=tmp)
        if out.returncode != 0:
            print(f"peer {ref} failed: {out.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
            return None
        return out.stdout.strip().splitlines()[-1]
