import numpy as np
import pytest
import torch

from sreinforce.algorithms.losses import is_loss, is_loss_grad, mc_loss, mc_loss_grad, returns_to_go


def test_returns_to_go_hand_example():
    # G_2 = 3, G_1 = 2 + 0.5*3 = 3.5, G_0 = 1 + 0.5*3.5 = 2.75
    np.testing.assert_allclose(returns_to_go(np.array([1.0, 2.0, 3.0]), 0.5), [2.75, 3.5, 3.0])
    np.testing.assert_allclose(returns_to_go(np.ones(4), 1.0), [4, 3, 2, 1])


def test_mc_gradient_raises_logprob_of_positively_rewarded_action():
    logits = torch.zeros(3, requires_grad=True)
    logp = torch.log_softmax(logits, 0)[1:2]
    mc_loss(logp, torch.tensor([5.0])).backward()
    # gradient descent on L_mc moves logit 1 up, the others down
    step = -logits.grad
    assert step[1] > 0 and step[0] < 0 and step[2] < 0
    # negative return: the opposite
    logits.grad = None
    logp = torch.log_softmax(logits, 0)[1:2]
    mc_loss(logp, torch.tensor([-5.0])).backward()
    assert -logits.grad[1] < 0


def test_is_loss_gradient_is_ratio_times_grad_logp_times_g():
    torch.manual_seed(0)
    logits = torch.randn(4, 3, requires_grad=True)
    actions = torch.tensor([0, 2, 1, 2])
    g = torch.tensor([1.0, -2.0, 0.5, 3.0])
    behavior = torch.log(torch.tensor([0.3, 0.5, 0.2, 0.6]))
    logp = torch.log_softmax(logits, 1).gather(1, actions[:, None]).squeeze(1)
    loss, stats = is_loss(logp, behavior, g, clip=0.0)
    loss.backward()
    got = logits.grad.clone()
    # expected: -sum ratio_t * G_t * grad log pi(a_t|s_t)
    logits.grad = None
    logp = torch.log_softmax(logits, 1).gather(1, actions[:, None]).squeeze(1)
    ratio = torch.exp(logp.detach() - behavior)
    (-(ratio * g * logp).sum()).backward()
    torch.testing.assert_close(got, logits.grad)
    # value of L_is is -sum ratio * G
    assert loss.item() == pytest.approx(float(-(ratio * g).sum()), rel=1e-6)
    assert stats["is_ratio_mean"] == pytest.approx(float(ratio.mean()), rel=1e-6)
    assert 0 < stats["is_ess"] <= 1


def test_is_ratio_clipping_bounds_weight_and_counts_clipped():
    logp = torch.log(torch.tensor([0.9, 0.9], requires_grad=True))
    behavior = torch.log(torch.tensor([0.01, 0.9]))  # ratios 90 and 1
    loss, stats = is_loss(logp, behavior, torch.tensor([1.0, 1.0]), clip=10.0)
    assert loss.item() == pytest.approx(-(10.0 + 1.0), rel=1e-6)
    assert stats["is_clip_frac"] == 0.5
    assert stats["is_ratio_max"] == pytest.approx(90.0, rel=1e-5)


@pytest.mark.parametrize("clip", [0.0, 10.0, 1.5])
def test_graph_free_losses_give_autograds_values_and_gradients_to_the_bit(clip):
    gen = torch.Generator().manual_seed(3)
    logp_value = torch.log(torch.rand(50, generator=gen) * 0.98 + 0.01)
    behavior = torch.log(torch.rand(50, generator=gen) * 0.98 + 0.01)
    g = torch.randn(50, generator=gen) * 20
    leaf = logp_value.clone().requires_grad_()
    ref_loss, ref_stats = is_loss(leaf, behavior, g, clip)
    ref_loss.backward()
    loss, dlogp, stats = is_loss_grad(logp_value, behavior, g, clip)
    assert torch.equal(loss, ref_loss.detach()) and torch.equal(dlogp, leaf.grad)
    assert stats == ref_stats
    if clip == 1.5:
        assert stats["is_clip_frac"] > 0  # the clipped branch is exercised
    leaf.grad = None
    mc_loss(leaf, g).backward()
    loss, dlogp = mc_loss_grad(logp_value, g)
    assert torch.equal(loss, mc_loss(logp_value, g)) and torch.equal(dlogp, leaf.grad)
