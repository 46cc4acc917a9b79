import numpy as np
import pytest
import torch

from sreinforce.policies.nn import PolicyNet
from sreinforce.policies.sampling import sample_categorical


def _net(discrete, head="shared", seed=0):
    torch.manual_seed(seed)
    return PolicyNet(5, (16, 16), "tanh", discrete, 3 if discrete else 2, head)


def test_categorical_outputs_are_distributions_and_match_numpy_rollout():
    net = _net(True)
    obs = np.random.default_rng(0).normal(size=(32, 5)).astype(np.float32)
    p = net.probs(torch.from_numpy(obs)).detach().numpy()
    assert p.shape == (32, 3)
    np.testing.assert_allclose(p.sum(1), 1, rtol=1e-6)
    fast = net.numpy_policy()
    q = np.stack([fast.params(o)[0] for o in obs])
    np.testing.assert_allclose(q, p, rtol=1e-5, atol=1e-6)


def test_gaussian_heads_match_numpy_and_logprob_is_normal_density():
    for head in ("shared", "separate"):
        net = _net(False, head)
        obs = np.random.default_rng(1).normal(size=(8, 5)).astype(np.float32)
        mean, log_std = net(torch.from_numpy(obs))
        fast = net.numpy_policy()
        for i, o in enumerate(obs):
            m, s = fast.params(o)
            np.testing.assert_allclose(m, mean[i].detach().numpy(), rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(s, log_std[i].exp().detach().numpy(), rtol=1e-5)
        a = torch.zeros(8, 2)
        expected = torch.distributions.Normal(mean, log_std.exp()).log_prob(a).sum(-1)
        torch.testing.assert_close(net.log_prob(torch.from_numpy(obs), a), expected)
    assert len(list(_net(False, "separate").parameters())) > len(list(_net(False).parameters()))


def test_numpy_sample_logprob_matches_torch():
    net = _net(False)
    fast = net.numpy_policy()
    obs = np.ones(5, dtype=np.float32)
    a, logp = fast.sample(obs, np.random.default_rng(3))
    torch_logp = net.log_prob(torch.from_numpy(obs)[None],
                              torch.tensor(a[None], dtype=torch.float32))
    assert abs(float(torch_logp.detach()) - logp) < 1e-4


def test_sample_categorical_frequencies():
    rng = np.random.default_rng(0)
    p = np.array([0.2, 0.5, 0.3])
    counts = np.bincount([sample_categorical(p, rng)[0] for _ in range(20000)], minlength=3)
    np.testing.assert_allclose(counts / 20000, p, atol=0.015)
    assert sample_categorical(np.array([0.0, 1.0]), rng) == (1, 0.0)


@pytest.mark.parametrize("activation", ["tanh", "relu", "elu"])
@pytest.mark.parametrize("hidden,n_actions", [((128,), 2), ((128, 128), 3), ((37, 5), 7)])
def test_hand_written_backward_is_autograd_to_the_bit(activation, hidden, n_actions):
    torch.manual_seed(0)
    net = PolicyNet(6, hidden, activation, True, n_actions)
    gen = torch.Generator().manual_seed(1)
    for T in (1, 2, 29, 200):
        obs = torch.randn(T, 6, generator=gen)
        act = torch.randint(0, n_actions, (T,), generator=gen)
        dlogp = torch.randn(T, generator=gen)
        net.zero_grad()
        ref = net.log_prob(obs, act)
        ref.backward(dlogp)
        expected = [p.grad.clone() for p in net.parameters()]
        net.zero_grad()
        logp, cache = net.log_prob_for_update(obs, act)
        net.accumulate_grad(cache, dlogp)
        assert torch.equal(logp, ref.detach()) and not logp.requires_grad
        for e, p in zip(expected, net.parameters(), strict=True):
            assert torch.equal(e, p.grad)
        net.accumulate_grad(cache, dlogp)  # accumulates, as autograd does into a .grad
        assert torch.equal(net.head.bias.grad, 2 * expected[-1])
