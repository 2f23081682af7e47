"""The hand-written network: forward and backward against torch autograd, dueling aggregation, Adam against torch."""

import numpy as np
import pytest
import torch

from agv_mujoco.agents.network import Adam, NetSpec, QNetwork, aggregate, init_params, layer_views


def torch_q(spec: NetSpec, params: np.ndarray, x: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    flat = torch.tensor(params, requires_grad=True)
    h, offset, sizes = torch.tensor(x), 0, spec.sizes
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        w = flat[offset:offset + a * b].reshape(a, b)
        offset += a * b
        h = h @ w + flat[offset:offset + b]
        offset += b
        if i < len(sizes) - 2:
            h = torch.relu(h)
    if spec.dueling:
        h = h[:, :1] + h[:, 1:] - h[:, 1:].mean(dim=1, keepdim=True)
    return h, flat


@pytest.mark.parametrize("dueling", [False, True])
def test_forward_and_backward_match_autograd(dueling):
    spec = NetSpec(6, (32, 32, 32), 4, dueling)
    rng = np.random.default_rng(0)
    net = QNetwork(spec, init_params(spec, rng))
    x = rng.standard_normal((16, 6)).astype(np.float32)
    upstream = rng.standard_normal((16, 4)).astype(np.float32)
    q, inputs = net.forward(x)
    grad = np.zeros_like(net.params)
    net.backward(upstream, inputs, grad)
    ref, flat = torch_q(spec, net.params, x)
    (ref * torch.tensor(upstream)).sum().backward()
    np.testing.assert_allclose(q, ref.detach().numpy(), atol=1e-5)
    np.testing.assert_allclose(grad, flat.grad.numpy(), atol=1e-5)
    np.testing.assert_allclose(net.q_values(x[3]), q[3], atol=1e-6)


def test_dueling_aggregation_is_value_plus_centred_advantage():
    out = np.array([[2.0, 1.0, 3.0, -1.0, 1.0]])  # V = 2, A = (1, 3, -1, 1), mean(A) = 1
    np.testing.assert_allclose(aggregate(out, dueling=True), [[2.0, 4.0, 0.0, 2.0]])
    q = aggregate(out, dueling=True)
    assert q.mean() == pytest.approx(out[0, 0])  # V is the mean of Q over actions
    np.testing.assert_array_equal(aggregate(out[:, 1:], dueling=False), out[:, 1:])


def test_paper_network_shape():
    spec = NetSpec()
    assert spec.sizes == [6, 128, 128, 128, 4]
    assert [w.shape for w, _ in layer_views(np.zeros(spec.n_params, np.float32), spec)] == [
        (6, 128), (128, 128), (128, 128), (128, 4)]
    assert NetSpec(dueling=True).sizes[-1] == 5


def test_adam_matches_torch():
    rng = np.random.default_rng(1)
    params = rng.standard_normal(50).astype(np.float32)
    ref = torch.tensor(params.copy(), requires_grad=True)
    ours = Adam(50, lr=1e-2)
    opt = torch.optim.Adam([ref], lr=1e-2)
    for _ in range(20):
        grad = rng.standard_normal(50).astype(np.float32)
        ours.step(params, grad)
        ref.grad = torch.tensor(grad)
        opt.step()
    np.testing.assert_allclose(params, ref.detach().numpy(), atol=1e-5)
