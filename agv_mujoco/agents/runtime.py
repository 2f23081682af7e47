"""CPU settings the learner needs to be fast; every loop that trains or acts calls `configure_cpu` first.

Measured on this project's 2-core machines (docs/results/speed.md): matmuls on 32x128 blocks are too small to
split, and with the cores shared a second thread only adds contention (NumPy/OpenBLAS fell from ~2200 to ~190 env
steps/s threaded; torch's own pool behaves alike).  One thread is what the paper's setting wants anyway.

Denormals: Adam's moments of weights whose gradients vanish (dead ReLUs, a goal cell rarely reached) decay into
the float32 denormal range, and every CPU operation on a denormal costs ~100 cycles.  For one learner that is a few
per cent, but K members batched in one tensor all pay for the worst one: one fused Adam step of K = 16 paper
networks measured 0.52 ms with normal gradients and 9.8 ms with denormal ones, 0.52 ms again under flush-to-zero
(``python scripts/bench/bench_sweep.py`` shows the whole effect).  So the learner's own tensor work runs inside
`flush_denormals`: flush-to-zero (what TensorFlow does by default on CPU) switched on for those calls only and off
again after, because the mode is per thread and process-wide in effect (it would change every later float
computation of the caller, and hypothesis, for one, refuses to run under it).  A member's results still do not
depend on K: every member's values are flushed the same way in any batch.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from threadpoolctl import threadpool_limits

_limits: threadpool_limits | None = None


def configure_cpu() -> None:
    """One BLAS thread and one torch thread for this process (idempotent)."""
    global _limits
    if _limits is None:
        _limits = threadpool_limits(limits=1, user_api="blas")
    torch.set_num_threads(1)


@contextmanager
def flush_denormals() -> Iterator[None]:
    """Flush-to-zero and denormals-are-zero for the body (see the module doc), then the IEEE default again."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)
