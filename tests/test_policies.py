import numpy as np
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
