"""The Q-network (Table 1: obs -> 128 -> 128 -> 128 -> 4, ReLU) as plain NumPy, with its own backward pass.

Why not PyTorch: with batch 32 and 128 units every tensor op is tiny, so a step's cost is framework overhead, not
arithmetic.  One forward/backward/Adam update in eager PyTorch took ~0.9 ms here (fused Adam, one thread); the same
update written out in NumPy on one flat float32 parameter vector takes ~0.45 ms, and acting on one observation
~10 us instead of ~40 us.  All parameters live in one contiguous array so that Adam, target syncs and checkpoints
are single vector operations.

Dueling (Wang et al. 2016) is an output convention, not a different trunk: the last layer has 1 + n_actions units
(V, A_0..A_3) and `aggregate` forms Q = V + A - mean(A).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DTYPE = np.float32


@dataclass(frozen=True)
class NetSpec:
    """The shape of a Q-network: input size, hidden widths, number of actions, and whether the head is dueling."""

    obs_dim: int = 6
    hidden: tuple[int, ...] = (128, 128, 128)
    n_actions: int = 4
    dueling: bool = False

    @property
    def sizes(self) -> list[int]:
        out = self.n_actions + 1 if self.dueling else self.n_actions
        return [self.obs_dim, *self.hidden, out]

    @property
    def n_params(self) -> int:
        s = self.sizes
        return sum(a * b + b for a, b in zip(s[:-1], s[1:], strict=True))


def layer_views(flat: np.ndarray, spec: NetSpec) -> list[tuple[np.ndarray, np.ndarray]]:
    """(W, b) views into a flat parameter (or gradient) vector; W is (fan_in, fan_out) so a batch is x @ W + b."""
    views, offset = [], 0
    s = spec.sizes
    for fan_in, fan_out in zip(s[:-1], s[1:], strict=True):
        w = flat[offset:offset + fan_in * fan_out].reshape(fan_in, fan_out)
        offset += fan_in * fan_out
        views.append((w, flat[offset:offset + fan_out]))
        offset += fan_out
    return views


def init_params(spec: NetSpec, rng: np.random.Generator) -> np.ndarray:
    """PyTorch's nn.Linear default, U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases, so that results
    compare with a torch implementation of the same network (the SB3 benchmark)."""
    flat = np.empty(spec.n_params, dtype=DTYPE)
    for w, b in layer_views(flat, spec):
        bound = 1.0 / np.sqrt(w.shape[0])
        w[...] = rng.uniform(-bound, bound, w.shape)
        b[...] = rng.uniform(-bound, bound, b.shape)
    return flat


def aggregate(out: np.ndarray, dueling: bool) -> np.ndarray:
    """Network output -> Q-values; for a dueling head Q = V + A - mean(A) (the mean makes V and A identifiable)."""
    if not dueling:
        return out
    adv = out[..., 1:]
    return out[..., :1] + adv - adv.mean(axis=-1, keepdims=True)


def aggregate_backward(grad_q: np.ndarray, dueling: bool) -> np.ndarray:
    """dLoss/d(output) from dLoss/dQ: dV = sum_a dQ_a, dA_a = dQ_a - mean(dQ)."""
    if not dueling:
        return grad_q
    out = np.empty((grad_q.shape[0], grad_q.shape[1] + 1), dtype=grad_q.dtype)
    out[:, 0] = grad_q.sum(axis=1)
    out[:, 1:] = grad_q - grad_q.mean(axis=1, keepdims=True)
    return out


class QNetwork:
    """A ReLU MLP over a flat parameter vector; `forward` keeps the activations that `backward` needs."""

    def __init__(self, spec: NetSpec, params: np.ndarray) -> None:
        if params.shape != (spec.n_params,):
            raise ValueError(f"expected {spec.n_params} parameters for {spec}, got {params.shape}")
        self.spec = spec
        self.params = params
        self.layers = layer_views(params, spec)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q for one observation (shape (obs_dim,)) or a batch (shape (n, obs_dim))."""
        h = np.asarray(obs, dtype=DTYPE)
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return aggregate(h, self.spec.dueling)

    def forward(self, obs: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Q for a batch and the layer inputs [x, h1, h2, h3] (post-ReLU) that `backward` reuses."""
        inputs = []
        h = np.asarray(obs, dtype=DTYPE)
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            inputs.append(h)
            h = h @ w + b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return aggregate(h, self.spec.dueling), inputs

    def backward(self, grad_q: np.ndarray, inputs: Sequence[np.ndarray], grad: np.ndarray) -> None:
        """Write dLoss/dparams into the flat vector `grad` given dLoss/dQ for the batch `forward` saw."""
        delta = aggregate_backward(grad_q, self.spec.dueling)
        grads = layer_views(grad, self.spec)
        for i in range(len(self.layers) - 1, -1, -1):
            gw, gb = grads[i]
            np.matmul(inputs[i].T, delta, out=gw)
            delta.sum(axis=0, out=gb)
            if i > 0:
                delta = delta @ self.layers[i][0].T
                delta *= inputs[i] > 0  # ReLU: inputs[i] is the post-ReLU activation of layer i - 1


DENORMAL_GUARD = 1e-30
"""Moments below this are set to zero every `GUARD_EVERY` updates."""
GUARD_EVERY = 64
"""Why: the first moment of a parameter whose gradient is zero (a dead ReLU unit) decays by 0.9 per update into the
float32 denormal range (< 1.2e-38), where each operation costs ~100 cycles (the update went from ~60 us to ~480 us).
In 64 updates a moment shrinks by at most 0.9**64 ~ 1e-3, so zeroing those below 1e-30 keeps them out of that range
without touching the process's floating-point mode; their contribution to a step (< 1e-22 x lr) is nil."""


class Adam:
    """Adam (Kingma & Ba) over one flat vector, with PyTorch's bias correction, done in place with two scratch
    buffers: ~10 vector ops per update regardless of the number of layers."""

    def __init__(self, n: int, lr: float = 1e-3, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        self.lr, (self.beta1, self.beta2), self.eps = lr, betas, eps
        self.m = np.zeros(n, dtype=DTYPE)
        self.v = np.zeros(n, dtype=DTYPE)
        self.t = 0
        self._tmp = np.empty(n, dtype=DTYPE)

    def step(self, params: np.ndarray, grad: np.ndarray) -> None:
        self.t += 1
        b1, b2, tmp = self.beta1, self.beta2, self._tmp
        self.m *= b1
        self.m += (1.0 - b1) * grad
        np.multiply(grad, grad, out=tmp)
        tmp *= 1.0 - b2
        self.v *= b2
        self.v += tmp
        np.multiply(self.v, 1.0 / (1.0 - b2 ** self.t), out=tmp)
        np.sqrt(tmp, out=tmp)
        tmp += self.eps
        np.divide(self.m, tmp, out=tmp)
        tmp *= self.lr / (1.0 - b1 ** self.t)
        params -= tmp
        if self.t % GUARD_EVERY == 0:
            for moment in (self.m, self.v):
                np.abs(moment, out=tmp)
                np.putmask(moment, tmp < DENORMAL_GUARD, 0.0)

    def state(self) -> dict[str, np.ndarray | int]:
        return {"m": self.m.copy(), "v": self.v.copy(), "t": self.t}

    def load_state(self, state: dict) -> None:
        self.m[...] = state["m"]
        self.v[...] = state["v"]
        self.t = int(state["t"])
