import math

import numpy as np
import pytest
import torch

from sreinforce.algorithms.optim import FlatAdam
from sreinforce.policies.nn import PolicyNet
from sreinforce.policies.sampling import sample_categorical


def _net(seed: int, obs: int, hidden: tuple, discrete: bool, n_out: int) -> PolicyNet:
    torch.manual_seed(seed)
    return PolicyNet(obs, hidden, "tanh", discrete, n_out)


def _steps(net: PolicyNet, opt, n: int, discrete: bool) -> list[float]:
    gen = torch.Generator().manual_seed(1)
    losses = []
    for _ in range(n):
        obs = torch.randn(17, net.trunk[0].in_features, generator=gen)
        if discrete:
            act = torch.randint(0, net.head.out_features, (17,), generator=gen)
        else:
            act = torch.randn(17, net.head.out_features, generator=gen)
        g = torch.randn(17, generator=gen)
        loss = -(net.log_prob(obs, act) * g).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return losses


@pytest.mark.parametrize("obs,hidden,discrete,n_out", [
    (4, (128,), True, 2),          # CartPole preset
    (6, (128, 128), True, 3),      # Acrobot preset
    (8, (128, 128), False, 2),     # LunarLander preset (mean and log-std heads)
])
def test_flat_adam_is_bitwise_torch_adam_on_preset_shapes(obs, hidden, discrete, n_out):
    a, b = _net(0, obs, hidden, discrete, n_out), _net(0, obs, hidden, discrete, n_out)
    la = _steps(a, torch.optim.Adam(a.parameters(), lr=1e-3), 40, discrete)
    lb = _steps(b, FlatAdam(b.parameters(), lr=1e-3), 40, discrete)
    assert la == lb
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(va, vb), ka


def test_flat_adam_odd_sizes_agree_to_float32_rounding():
    a, b = _net(0, 5, (37, 23), True, 3), _net(0, 5, (37, 23), True, 3)
    _steps(a, torch.optim.Adam(a.parameters(), lr=1e-3), 30, True)
    _steps(b, FlatAdam(b.parameters(), lr=1e-3), 30, True)
    for va, vb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.allclose(va, vb, rtol=0, atol=1e-6)
    moved = [float((p - q).abs().max().detach()) for p, q in
             zip(a.parameters(), _net(0, 5, (37, 23), True, 3).parameters(), strict=True)]
    assert min(moved) > 1e-3  # and both did train


def test_flat_adam_state_dict_interchanges_with_torch_adam():
    ref, net = _net(0, 4, (128,), True, 2), _net(0, 4, (128,), True, 2)
    ref_opt, opt = torch.optim.Adam(ref.parameters(), lr=3e-4), FlatAdam(net.parameters(), 3e-4)
    _steps(ref, ref_opt, 5, True)
    _steps(net, opt, 5, True)
    sd = opt.state_dict()
    assert sd["state"][0]["step"].item() == 5.0 and set(sd["state"]) == {0, 1, 2, 3}
    # torch's state loads into FlatAdam and the next steps are identical
    fresh = _net(0, 4, (128,), True, 2)
    fresh.load_state_dict(ref.state_dict())
    flat = FlatAdam(fresh.parameters(), 3e-4)
    flat.load_state_dict(ref_opt.state_dict())
    assert _steps(fresh, flat, 3, True) == _steps(ref, ref_opt, 3, True)
    # and FlatAdam's state loads into torch's Adam
    back = torch.optim.Adam(_net(0, 4, (128,), True, 2).parameters(), lr=1.0)
    back.load_state_dict(sd)
    assert back.param_groups[0]["lr"] == 3e-4
    assert torch.equal(back.state_dict()["state"][2]["exp_avg"], sd["state"][2]["exp_avg"])
    with pytest.raises(ValueError, match="does not match"):
        FlatAdam(_net(0, 4, (64,), True, 2).parameters(), 1e-3).load_state_dict(sd)


def test_flat_adam_follows_lr_changes_and_set_to_none_grads():
    a, b = _net(0, 4, (128,), True, 2), _net(0, 4, (128,), True, 2)
    ta, fb = torch.optim.Adam(a.parameters(), lr=1e-3), FlatAdam(b.parameters(), lr=1e-3)
    ta.param_groups[0]["lr"] = fb.param_groups[0]["lr"] = 2e-4
    b.zero_grad(set_to_none=True)  # detaches .grad from the flat buffer: must still work
    loss = b.log_prob(torch.ones(3, 4), torch.tensor([0, 1, 1])).sum()
    loss.backward()
    fb.step()
    a.log_prob(torch.ones(3, 4), torch.tensor([0, 1, 1])).sum().backward()
    ta.step()
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))
    assert not torch.equal(a.head.bias, _net(0, 4, (128,), True, 2).head.bias)
    # a parameter left without a gradient counts as a zero gradient, not a crash
    b.zero_grad()
    before = [p.clone() for p in b.parameters()]
    fb.step()
    assert all(p.grad is not None for p in b.parameters())
    assert not all(torch.equal(p, q) for p, q in zip(before, b.parameters(), strict=True))


def _numpy_draw(p, rng):
    c = np.cumsum(p, dtype=np.float64)
    a = min(int(np.searchsorted(c, rng.random() * c[-1], side="right")), len(p) - 1)
    return a, math.log(max(float(p[a]) / c[-1], 1e-300))


def test_python_categorical_draw_is_bitwise_the_numpy_draw():
    gen = np.random.default_rng(5)
    for trial in range(3000):
        k = int(gen.integers(1, 40))
        p = gen.dirichlet(np.full(k, 0.3)).astype(np.float32 if trial % 2 else np.float64)
        p[gen.integers(k)] = 0.0 if trial % 5 == 0 else p[0]
        if p.sum() == 0:
            continue
        seed = int(gen.integers(1 << 30))
        assert (sample_categorical(p, np.random.default_rng(seed))
                == _numpy_draw(p, np.random.default_rng(seed)))
