"""The syntax loss (`--grammar-coef`, train.grammar_nll): its mask rows and what a step does."""

import numpy as np
import pytest
import torch

from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.generator import GeneratorConfig, StackGRU
from sreinforce.chem.grammar import GrammarTracker, allowed_next, legal_next
from sreinforce.chem.train import grammar_nll, policy_step
from sreinforce.chem.vocab import END_ID, INDEX, encode, pad_ids

TINY = GeneratorConfig(hidden=16, stack_width=4, stack_depth=8, embedding=8, max_length=8)


def test_legal_rows_follow_the_tracker_and_stop_at_the_first_syntax_error():
    seq = np.array(encode("c1ccccc1O"))
    ok, n = legal_next(seq)
    assert ok.shape == (len(seq) - 1, 45) and n == len(seq) - 1  # valid: every row counts
    g = GrammarTracker()
    for ch in "c1cc":
        g.push(ch)
    assert np.array_equal(ok[4], allowed_next(g))  # row t: the mask after seq[1:t+1]
    assert not ok[4][END_ID] and ok[-1][END_ID]    # no end with ring 1 open; at the end, yes
    # ending with the ring open: the rows stop at that end, which its row forbids
    ok, n = legal_next(np.array(encode("c1cc")))
    assert n == 5 and not ok[4][END_ID]
    # a ")" at depth 0 is the error at row 1; nothing after it counts
    ok, n = legal_next(np.array(encode("C)CCO")))
    assert n == 2 and not ok[1][INDEX[")"]]


def test_grammar_nll_is_the_illegal_mass_and_a_step_moves_it_off():
    torch.manual_seed(0)
    model = StackGRU(TINY)
    seqs = [np.array(encode("C1CC")), np.array(encode("CO"))]
    ids, mask = (torch.from_numpy(a) for a in pad_ids(seqs))

    def loss():
        with torch.no_grad():
            _, full = model.token_logp(ids, mask, full=True)
            return full, float(grammar_nll(full, seqs))

    full, start = loss()
    # by hand: -log sum of the legal tokens' probabilities over each counted row
    want = 0.0
    for b, seq in enumerate(seqs):
        ok, n = legal_next(seq)
        p = full[b, :n].exp().numpy()
        want -= np.log((p * ok[:n]).sum(1)).sum()
    assert start == pytest.approx(want, rel=1e-5) and start > 0.5
    # the loss alone (zero rewards) lowers it: a step moves probability to legal tokens
    batch = {"seqs": seqs, "rewards": np.zeros(2), "behavior_logp": [None, None]}
    config = ReleaseConfig(grammar_coef=1.0, lr=1e-2)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    for _ in range(30):
        stats = policy_step(model, opt, batch, config, use_is=False)
    assert stats["grammar_nll"] < start / 4 and loss()[1] < start / 4


def test_grammar_coef_is_validated():
    from sreinforce.errors import UserError

    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(UserError, match="grammar_coef"):
            ReleaseConfig(grammar_coef=bad).validate()
