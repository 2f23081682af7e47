"""CPU settings the learner needs to be fast; every loop that trains or acts calls `configure_cpu` first.

Measured on this project's 2-core machines (DESIGN.md, "Learning facts"): matmuls on 32x128 blocks are too small to
split, and with the cores shared a second thread only adds contention (NumPy/OpenBLAS fell from ~2200 to ~190 env
steps/s threaded; torch's own pool behaves alike).  One thread is what the paper's setting wants anyway.

Denormals: the NumPy learner this replaced had to zero Adam moments that decayed into the float32 denormal range
(each operation on one cost ~100 cycles).  torch's CPU kernels are not slowed by them here: 30 episodes of B-PER on
paper-10 ran as fast with ``torch.set_flush_denormal(True)`` as without and gave the same metrics
(docs/algorithms.md), so the process's floating-point mode is left alone (flush-to-zero is process-wide: it would
change every later float computation of the caller, and hypothesis, for one, refuses to run under it).
"""

from __future__ import annotations

import torch
from threadpoolctl import threadpool_limits

_limits: threadpool_limits | None = None


def configure_cpu() -> None:
    """One BLAS thread and one torch thread for this process (idempotent)."""
    global _limits
    if _limits is None:
        _limits = threadpool_limits(limits=1, user_api="blas")
    torch.set_num_threads(1)
