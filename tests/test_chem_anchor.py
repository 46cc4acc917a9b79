"""The forward-KL anchor (chem/anchor.py): which prior molecules it keeps, and what it does."""

import copy

import numpy as np
import pytest
import torch

pytest.importorskip("rdkit")

from sreinforce.chem.anchor import PriorAnchor
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.generator import GeneratorConfig, StackGRU
from sreinforce.chem.train import finetune, finished_smiles, policy_step
from sreinforce.chem.vocab import INDEX, pad_ids

TINY = GeneratorConfig(hidden=16, stack_width=4, stack_depth=8, embedding=8, max_length=8)


def short_pays(smiles):
    """Toy reward: 11 for a finished string of at most 4 characters, 1 for a longer one, 0 if
    unfinished (the tiny untrained generator rarely writes chemistry)."""
    return np.array([0.0 if not s else (11.0 if len(s) <= 4 else 1.0) for s in smiles])


def test_anchor_keeps_new_in_range_molecules_only():
    torch.manual_seed(0)
    prior = StackGRU(TINY)
    config = ReleaseConfig(anchor_coef=1.0, anchor_draw=200, anchor_batch=1000)
    anchor = PriorAnchor(prior, short_pays, config)
    first = [finished_smiles(s) for s in anchor.draw()]
    assert first and all(len(s) <= 4 for s in first)
    # each canonical molecule once, within a draw and across draws
    from sreinforce.chem.molecules import canonical

    keys = [canonical(s) or s for s in first]
    assert len(set(keys)) == len(keys)
    second = [canonical(finished_smiles(s)) or finished_smiles(s) for s in anchor.draw()]
    assert not set(second) & set(keys)
    assert anchor.drawn == 400 and len(anchor.used) == len(keys) + len(second)
    # the same seed draws the same anchors
    again = PriorAnchor(prior, short_pays, config)
    assert [finished_smiles(s) for s in again.draw()] == first


def test_anchor_batch_caps_a_draw():
    torch.manual_seed(0)
    prior = StackGRU(TINY)
    free = ReleaseConfig(anchor_coef=1.0, anchor_draw=400, anchor_batch=1000)
    found = PriorAnchor(prior, short_pays, free).draw()
    assert len(found) >= 3
    capped = PriorAnchor(prior, short_pays,
                         ReleaseConfig(anchor_coef=1.0, anchor_draw=400, anchor_batch=2)).draw()
    assert [finished_smiles(s) for s in capped] == [finished_smiles(s) for s in found[:2]]


def test_anchor_step_raises_the_anchors_likelihood():
    """With zero rewards the anchor is the step's only gradient: it lowers the anchors' NLL."""
    torch.manual_seed(1)
    model = StackGRU(TINY)
    anchors = [np.array([0, INDEX["C"], INDEX["O"], 1]), np.array([0, INDEX["C"], 1])]
    ids, mask = (torch.from_numpy(a) for a in pad_ids(anchors))

    def nll(m):
        with torch.no_grad():
            return float(-m.token_logp(ids, mask).sum()) / 2

    batch = {"seqs": [np.array([0, INDEX["N"], 1])], "rewards": np.zeros(1),
             "behavior_logp": [None]}
    config = ReleaseConfig(anchor_coef=1.0, anchor_batch=2, lr=1e-2)
    start = nll(model)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    for _ in range(30):
        stats = policy_step(model, opt, batch, config, use_is=False, anchor=anchors)
    assert stats["anchor_nll"] < start / 2 and nll(model) < start / 2
    # without anchors the same step leaves the model where it was (zero rewards, no KL)
    still = copy.deepcopy(model)
    policy_step(still, torch.optim.Adam(still.parameters(), lr=1e-2), batch, config,
                use_is=False, anchor=None)
    assert all(torch.equal(a, b) for a, b in zip(model.parameters(), still.parameters(),
                                                 strict=True))


def test_finetune_with_the_anchor_is_deterministic_and_off_changes_nothing():
    def tune(**kw):
        torch.manual_seed(0)
        model = StackGRU(TINY)
        config = ReleaseConfig(n_iterations=2, n_policy=2, n_policy_replay=4, max_tries=1,
                               lr=1e-2, **kw)
        out = finetune(model, short_pays, config, log=lambda _: None)
        return [p.detach().clone() for p in model.parameters()], out

    a, out_a = tune(anchor_coef=2.0, anchor_draw=200)
    b, _ = tune(anchor_coef=2.0, anchor_draw=200)
    plain, out_plain = tune()
    plain2, _ = tune(anchor_draw=7)  # anchor settings without the coefficient: no anchor
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert all(torch.equal(x, y) for x, y in zip(plain, plain2, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, plain, strict=True))
    assert out_a["anchor_molecules"] > 0 and out_plain["anchor_molecules"] == 0
    assert all(r["anchor_nll"] > 0 for r in out_a["rows"])
    assert "anchor_nll" not in out_plain["rows"][0]


def test_anchor_settings_are_validated():
    from sreinforce.errors import UserError

    with pytest.raises(UserError, match="anchor_coef"):
        ReleaseConfig(anchor_coef=-1.0).validate()
    with pytest.raises(UserError, match="anchor_batch"):
        ReleaseConfig(anchor_batch=0).validate()
