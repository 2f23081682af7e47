"""CPU settings the NumPy learner needs to be fast; every loop that trains or acts calls `configure_cpu` first.

Measured on this project's 2-core machines (DESIGN.md, "Learning facts"): OpenBLAS's matmuls on 32x128 blocks are
too small to split, and with the cores shared the threaded version fell from ~2200 to ~190 env steps/s.  One thread
is what the paper's setting wants anyway.  (Denormals, the other slowdown, are kept out by `network.Adam` itself
rather than by switching the process to flush-to-zero, which would change every later float computation of the
caller's process: hypothesis, for one, then refuses to run.)
"""

from __future__ import annotations

import torch
from threadpoolctl import threadpool_limits

_limits: threadpool_limits | None = None


def configure_cpu() -> None:
    """One BLAS thread for this process (idempotent)."""
    global _limits
    if _limits is None:
        _limits = threadpool_limits(limits=1, user_api="blas")
    torch.set_num_threads(1)
