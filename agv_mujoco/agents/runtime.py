"""CPU settings the NumPy learner needs to be fast; every loop that trains or acts calls `configure_cpu` first.

Both were measured on this project's 2-core machines (DESIGN.md, "Learning facts"):
- OpenBLAS threads: its matmuls on 32x128 blocks are too small to split, and with the cores shared the threaded
  version fell from ~2200 to ~190 env steps/s.  One thread is what the paper's setting wants anyway.
- Denormals: Adam's first moment of a parameter whose gradient is zero (a dead ReLU unit) decays by 0.9 per step
  into the float32 denormal range, where each operation costs ~100 cycles; the Adam step went from ~60 us to
  ~480 us.  Flushing denormals to zero changes no figure that matters (they are below 1e-38).
"""

from __future__ import annotations

import torch
from threadpoolctl import threadpool_limits

_limits: threadpool_limits | None = None


def configure_cpu() -> None:
    """One BLAS thread and flush-to-zero for this process (idempotent)."""
    global _limits
    if _limits is None:
        _limits = threadpool_limits(limits=1, user_api="blas")
    torch.set_flush_denormal(True)
    torch.set_num_threads(1)
