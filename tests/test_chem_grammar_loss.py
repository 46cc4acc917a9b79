"""The syntax loss (`--grammar-coef`, train.grammar_nll): its mask rows and what a step does."""

import numpy as np
import pytest
import torch

from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.generator import GeneratorConfig, StackGRU
from sreinforce.chem.grammar import GrammarTracker, allowed_next, legal_next
from sreinforce.chem.train import grammar_nll, policy_step
from sreinforce.chem.vocab import END_ID, INDEX, TOKENS, encode, pad_ids
from sreinforce.chem.vocab import finished_smiles as finished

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


def test_masked_policy_scores_what_it_samples():
    """--grammar-mask: StackGRU.grammar samples under the mask and its log-probabilities are
    the masked softmax's: the legal tokens sum to 1, the forbidden ones are 0 exactly."""
    from sreinforce.chem.generator import legal_mask

    torch.manual_seed(0)
    model = StackGRU(TINY)
    model.grammar = True
    ids, mask = model.sample(40, torch.Generator().manual_seed(1))
    seqs = [row[m] for row, m in zip(ids, mask, strict=True)]
    for seq in seqs:  # every drawn token is one the mask allowed
        ok, n = legal_next(seq)
        assert all(ok[t, seq[t + 1]] for t in range(n)) and n == len(seq) - 1
    ids_t, mask_t = (torch.from_numpy(a) for a in pad_ids(seqs))
    legal = legal_mask(ids_t)
    with torch.no_grad():
        logp, full = model.token_logp(ids_t, mask_t, full=True)
        model.grammar = False
        plain, plain_full = model.token_logp(ids_t, mask_t, full=True)
    tm = mask_t[:, 1:]
    p = full.exp()
    assert torch.allclose((p * legal).sum(-1)[tm], torch.ones(int(tm.sum())), atol=1e-5)
    assert float(p[~legal].max()) == 0.0 and torch.isfinite(full).all()
    # masked log pi = unmasked log pi - log P(legal) at every counted position
    legal_mass = torch.logsumexp(plain_full.masked_fill(~legal, float("-inf")), -1)
    assert torch.allclose(logp[tm], (plain - legal_mass)[tm], atol=1e-4)
    assert float((logp - plain)[tm].sum()) > 0.1  # the tiny net puts mass on illegal tokens
    # a token the mask forbids, in a sequence drawn without it, stays allowed (finite logp)
    bad = torch.from_numpy(pad_ids([np.array(encode("C)C"))])[0])
    assert legal_mask(bad)[0, 1, INDEX[")"]]


def test_masked_step_scores_with_the_masked_log_probabilities():
    """policy_step on the masked policy: its loss is -(1/B) sum R log pi_masked, and the KL to
    the (masked) prior is finite, 0 before the first step."""
    import copy

    torch.manual_seed(0)
    model = StackGRU(TINY)
    model.grammar = True
    prior = copy.deepcopy(model).requires_grad_(False)
    seqs = [np.array(encode("C1CC1")), np.array(encode("CO"))]
    ids, mask = (torch.from_numpy(a) for a in pad_ids(seqs))
    with torch.no_grad():
        masked = float(model.token_logp(ids, mask).sum())
        model.grammar = False
        plain = float(model.token_logp(ids, mask).sum())
        model.grammar = True
    assert masked - plain > 0.1
    batch = {"seqs": seqs, "rewards": np.ones(2), "behavior_logp": [None, None]}
    config = ReleaseConfig(grammar_mask=True, kl_coef=0.5, baseline="none", gamma=1.0)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    stats = policy_step(model, opt, batch, config, use_is=False, prior=prior)
    assert stats["loss"] == pytest.approx(-masked / 2, rel=1e-5)
    assert stats["kl_prior"] == pytest.approx(0.0, abs=1e-6)
    stats = policy_step(model, opt, batch, config, use_is=False, prior=prior)
    assert 0 < stats["kl_prior"] < 10


def test_grammar_mask_is_validated():
    from sreinforce.errors import UserError

    with pytest.raises(UserError, match="use one of them"):
        ReleaseConfig(grammar_mask=True, grammar_coef=1.0).validate()
    ReleaseConfig(grammar_mask=True).validate()
    ReleaseConfig(grammar_mask=True, algo="s-release").validate()


def test_grammar_mask_clashes_are_one_line_errors(capsys, tmp_path):
    from sreinforce.cli import main

    for extra, needle in ((["--grammar-coef", "1"], "use one of them"),
                          (["--grammar-coef", "0.5", "--algo", "s-release"], "use one of them")):
        out = tmp_path / "x"
        assert main(["chem", "train", "--grammar-mask", *extra, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err
        assert not out.exists()



@pytest.mark.parametrize("algo", ["release", "s-release"])
def test_masked_run_end_to_end_with_shipped_weights(tmp_path, algo):
    """chem train --grammar-mask with the anchor, tiny budget: the run is masked from its
    before row to its after row (what ends parses), and the saved generator says so. With
    S-ReLeaSE the formulas sample under the mask too: their IS steps' log-probabilities are
    the masked policy's, and what they generate alone keeps the syntax."""
    import csv

    from rdkit import Chem, RDLogger

    from sreinforce.chem.generator import load
    from sreinforce.chem.run import run
    from sreinforce.runio import read_json

    RDLogger.DisableLog("rdApp.*")

    def broken(smiles):
        return sum(Chem.MolFromSmiles(s, sanitize=False) is None for s in smiles if s)

    config = ReleaseConfig(algo=algo, grammar_mask=True, anchor_coef=0.5, n_iterations=2,
                           n_policy=2, n_policy_replay=8, n_to_generate=16, eval_n=60,
                           fcd_n=10, baseline="mean", max_tries=1, formula_n=40, sr_start=1,
                           sr_every=1, is_start=2, sr_population=20, sr_generations=2,
                           sr_sync=True)
    summary = run(config, tmp_path / "run", log=lambda _: None)
    for name in ("samples_before.csv", "samples_after.csv"):
        with open(tmp_path / "run" / name) as f:
            smiles = [r["smiles"] for r in csv.DictReader(f)]
        assert len(smiles) == 60 and sum(map(bool, smiles)) >= 45 and broken(smiles) <= 2
    assert summary["after"]["validity"] > 0.6 and summary["anchor_molecules"] > 0
    _, meta = load(tmp_path / "run" / "generator_finetuned.pt")
    assert meta["grammar_mask"] is True
    if algo == "s-release":
        from sreinforce.chem.symbolic_policy import SymbolicTokenPolicy
        from sreinforce.symbolic.expression import Expression

        saved = read_json(tmp_path / "run" / "formulas.json")
        assert saved["grammar_mask"] is True and summary["formula_only"]["n"] == 40
        exprs = [Expression.from_json(e) for e in saved["final"]]
        from sreinforce.chem.state import prefix_states

        sym = SymbolicTokenPolicy(exprs, saved["state"], np.array(saved["final_bounds"]),
                                  grammar=True)
        seqs, logps = sym.sample(60, 100, np.random.default_rng(0))
        gain = []
        for seq, lp in zip(seqs, logps, strict=True):  # every drawn token legal
            ok, n = legal_next(seq)
            assert n == len(seq) - 1 and all(ok[t, seq[t + 1]] for t in range(n))
            assert np.all(lp <= 0) and np.all(np.isfinite(lp))
            # its log-probability is the masked one: pi_sym renormalised over the legal tokens
            text = "".join(TOKENS[k] for k in seq[1:] if k != END_ID)
            states = prefix_states(text, saved["state"])[:len(lp)]
            plain = sym.log_probs(states)[np.arange(len(lp)), seq[1:len(lp) + 1]]
            legal = sym.log_probs(states, ok[:len(lp)])[np.arange(len(lp)), seq[1:len(lp) + 1]]
            assert np.allclose(lp, legal)
            gain.append(lp - plain)
        assert broken([finished(s) for s in seqs]) <= 2
        assert np.concatenate(gain).min() >= -1e-9 and np.concatenate(gain).max() > 1e-3


def test_masked_targets_are_the_masked_policy_on_legal_tokens_only():
    """S-ReLeaSE under the mask fits log pi_masked(k | s), NaN where k is forbidden (each
    token's formula then sees only the states where it is legal); --sr-unmasked-targets
    fits the unmasked network everywhere; the bounds skip the undefined rows."""
    from sreinforce.chem.train import sr_data, target_bounds

    torch.manual_seed(0)
    model = StackGRU(TINY)
    model.grammar = True
    seqs = [np.array(encode("C1CC1")), np.array(encode("CO"))]
    config = ReleaseConfig(algo="s-release", grammar_mask=True)
    X, Y, info = sr_data(model, seqs, np.ones(2), config)
    assert Y.shape == (len(X), 45) == (info["rows"], 45) == (6 + 3, 45)
    want = np.concatenate([legal_next(s)[0] for s in seqs])
    assert np.array_equal(np.isfinite(Y), want)
    assert np.allclose(np.log(np.nansum(np.exp(Y), axis=1)), 0.0, atol=1e-6)
    b = target_bounds(Y)
    assert np.allclose(b[0][want.any(0)], np.nanmin(Y, 0)[want.any(0)])
    assert (b[:, ~want.any(0)] == -30).all()
    import dataclasses

    _, Y_plain, _ = sr_data(model, seqs, np.ones(2), dataclasses.replace(
        config, sr_masked_targets=False))
    assert np.isfinite(Y_plain).all()
    assert np.allclose(np.log(np.exp(Y_plain).sum(1)), 0.0, atol=1e-6)
    assert (Y[want] >= Y_plain[want] - 1e-9).all()  # renormalised over fewer tokens
