"""sreinforce.chem: alphabet, stack, generator, predictor, fingerprints, state, reward."""

import random

import numpy as np
import pytest
import torch

pytest.importorskip("rdkit")

from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.evaluate import describe
from sreinforce.chem.generator import GeneratorConfig, StackGRU, stack_update
from sreinforce.chem.molecules import FP_BITS, fingerprint_of, parse
from sreinforce.chem.predictor import LogPPredictor, PredictorConfig
from sreinforce.chem.pretrain import pretrain_predictor
from sreinforce.chem.reward import logp_reward
from sreinforce.chem.state import prefix_states
from sreinforce.chem.vocab import (
    N_TOKENS,
    TOKENS,
    decode,
    encode,
    load_corpus,
    pad_batch,
)
from sreinforce.errors import UserError

TINY = GeneratorConfig(hidden=32, stack_width=4, stack_depth=8, embedding=16, max_length=60)


@pytest.fixture(scope="module")
def corpus():
    return load_corpus()


def test_alphabet_is_releases_45_tokens():
    assert N_TOKENS == 45 and len(set(TOKENS)) == 45
    assert TOKENS[:3] == ("<", ">", "\n")
    assert set("0123456789#%()+-/.=@[]\\ABCFHINOPSceilnoprs") <= set(TOKENS)


def test_round_trip_on_embedded_corpus(corpus):
    assert len(corpus) > 14_000
    for s in corpus:
        assert decode(encode(s)) == s


def test_out_of_alphabet_smiles_rejected_with_the_characters():
    with pytest.raises(UserError, match=r"character\(s\) 'a' outside the 45-token"):
        encode("C[Na+]")
    with pytest.raises(UserError, match="outside"):
        encode("C>C")


def test_pad_batch_masks_padding():
    ids, mask = pad_batch(["C", "CCO"])
    assert ids.shape == (2, 5) and mask.sum(1).tolist() == [3, 5]
    assert decode(ids[0]) == "C" and decode(ids[1]) == "CCO"


def test_stack_push_pop_noop_on_hand_example():
    stack = torch.tensor([[[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]])  # top first
    v = torch.tensor([[9.0, 8.0]])
    push = stack_update(stack, v, torch.tensor([[1.0, 0.0, 0.0]]))
    pop = stack_update(stack, v, torch.tensor([[0.0, 1.0, 0.0]]))
    noop = stack_update(stack, v, torch.tensor([[0.0, 0.0, 1.0]]))
    assert push[0].tolist() == [[9, 8], [1, 1], [2, 2]]  # bottom cell falls off
    assert pop[0].tolist() == [[2, 2], [3, 3], [0, 0]]  # zeros enter at the bottom
    assert noop[0].tolist() == stack[0].tolist()
    mix = stack_update(stack, v, torch.tensor([[0.5, 0.25, 0.25]]))
    assert torch.allclose(mix, 0.5 * push + 0.25 * pop + 0.25 * noop)


def test_generator_prefers_training_smiles_over_shuffled_ones(corpus):
    torch.manual_seed(0)
    rng = random.Random(0)
    train = rng.sample([s for s in corpus if len(s) <= 30], 48)
    shuffled = ["".join(rng.sample(s, len(s))) for s in train]
    model = StackGRU(TINY)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    ids, mask = (torch.from_numpy(a) for a in pad_batch(train))
    for _ in range(40):
        loss = model.nll(ids, mask)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        real = model.nll(ids, mask).item()
        fake = model.nll(*(torch.from_numpy(a) for a in pad_batch(shuffled))).item()
    assert real < fake - 0.3


def test_batched_sampling_stops_at_end_token():
    model = StackGRU(GeneratorConfig(hidden=16, stack_width=4, stack_depth=8, embedding=8,
                                     max_length=20))
    ids, mask = model.sample(16, generator=torch.Generator().manual_seed(0))
    assert ids.shape[0] == 16 and ids.shape[1] <= 22 and (ids[:, 0] == 0).all()
    for row, m in zip(ids, mask, strict=True):
        seq = row[m]
        assert (seq[1:-1] != 1).all()  # '>' only at the end of the kept part


def test_predictor_fits_small_set_better_than_the_mean(corpus, tmp_path):
    from sreinforce.chem.molecules import crippen_logp

    smiles = corpus[:300]
    y = np.array([crippen_logp(s) for s in smiles])
    meta = pretrain_predictor(smiles, y, tmp_path, PredictorConfig(embedding=16, hidden=32,
                              dense=32), epochs=12, batch=32, lr=5e-3, log=lambda _: None)
    assert (tmp_path / "predictor-crippen.pt").exists()
    model = LogPPredictor(PredictorConfig(embedding=16, hidden=32, dense=32))
    model.load_state_dict(torch.load(tmp_path / "predictor-crippen.pt",
                                     weights_only=True)["state_dict"])
    mse = float(np.mean((model.predict(smiles) - y) ** 2))
    assert mse < 0.75 * np.var(y)
    assert meta["held_r2"] > 0.0


def test_reward_is_11_inside_open_range_1_otherwise_0_invalid():
    logps = {"CCO": 2.0, "CC": 1.0, "CCCC": 4.5, "c1ccccc1": 3.999}
    reward = logp_reward(lambda s: np.array([logps[x] for x in s]), ReleaseConfig())
    r = reward(["CCO", "CC", "CCCC", "c1ccccc1", "C1CC", "", "C\nC"])
    assert r.tolist() == [11.0, 1.0, 1.0, 11.0, 0.0, 0.0, 0.0]


def test_state_of_partial_smiles_is_fp_of_longest_parsable_prefix():
    s = "c1ccccc1C(=O"
    states = prefix_states(s)
    assert states.shape == (len(s) + 1, FP_BITS)
    assert not states[:8].any()  # '', 'c', ..., 'c1cccc': nothing parses
    np.testing.assert_array_equal(states[8], fingerprint_of(parse("c1ccccc1")))
    toluene = fingerprint_of(parse("c1ccccc1C"))
    for t in range(9, len(s) + 1):  # 'c1ccccc1C(', '(=', '(=O' do not parse
        np.testing.assert_array_equal(states[t], toluene)
    assert int(toluene.sum()) == 11 and not np.array_equal(states[8], toluene)


def test_describe_counts_validity_uniqueness_novelty():
    smiles = ["CCO", "OCC", "c1ccccc1", "C1CC", "CCN"]
    m, rows = describe(smiles, lambda s: np.full(len(s), 2.0), frozenset({"CCO"}))
    assert m["validity"] == 0.8
    assert m["uniqueness"] == 0.75  # CCO and OCC are one molecule
    assert m["novelty"] == pytest.approx(2 / 3)
    assert m["in_range_predictor"] == 1.0 and not rows[3]["valid"]


def test_pretrain_cli_on_a_tiny_corpus(tmp_path, capsys):
    from sreinforce.cli import main

    corpus = tmp_path / "tiny.smi"
    corpus.write_text("smiles\nCCO\nc1ccccc1\nCC(=O)O\nCCN\nCCCl\nC1CCCCC1\nOCC(O)CO\n")
    out = tmp_path / "w"
    argv = ["chem", "pretrain", "--corpus", str(corpus), "--out", str(out), "--steps", "3",
            "--hidden", "16", "--stack-width", "2", "--stack-depth", "4", "--epochs", "1",
            "--labels", "crippen"]
    assert main(argv) == 0
    assert {"generator.pt", "generator.json", "predictor-crippen.pt"} <= {
        p.name for p in out.iterdir()}
    assert "corpus: 7 SMILES" in capsys.readouterr().out
    assert main(["chem", "pretrain", "--corpus", str(tmp_path / "none.smi")]) == 2


def test_random_smiles_rewrite_the_same_molecule_reproducibly_and_keep_what_they_cannot():
    from sreinforce.chem.molecules import RandomSmiles, canonical

    smiles = ["c1ccc(cc1)C(=O)NCCO", "CC(C)Cc1ccc(cc1)C(C)C(=O)O", "C1CC"]
    rewrite = RandomSmiles(smiles, max_length=100)
    a = [rewrite(smiles, random.Random(3)) for _ in range(2)]
    assert a[0] == a[1]  # the same rng, the same strings
    forms = {s for k in range(20) for s in rewrite(smiles[:1], random.Random(k))}
    assert len(forms) >= 5  # many atom orders ...
    assert {canonical(s) for s in forms} == {canonical(smiles[0])}  # ... of one molecule
    assert rewrite(["C1CC"], random.Random(0)) == ["C1CC"]  # unparsable: kept as given
    short = RandomSmiles(smiles[:1], max_length=len(smiles[0]) - 1)
    assert short(smiles[:1], random.Random(0)) == smiles[:1]  # too long: kept as given


def test_pretrain_with_randomized_smiles_records_it_and_changes_the_training(tmp_path):
    from sreinforce.chem.pretrain import pretrain_generator

    corpus = ["CCOc1ccccc1", "c1ccc(cc1)C(=O)N", "CC(=O)Oc1ccccc1C(=O)O", "CCN(CC)CC",
              "OCC(O)CO", "C1CCCCC1N", "Clc1ccc(Cl)cc1", "CC(C)CO"]
    metas = [pretrain_generator(corpus, tmp_path / str(r), TINY, steps=4, batch=4,
                                eval_every=100, randomize=r, log=lambda t: None)
             for r in (False, True)]
    assert [m["randomize"] for m in metas] == [False, True]
    nll = [m["history"][-1]["held_nll"] for m in metas]
    assert nll[0] != nll[1] and all(np.isfinite(nll))
    pred = pretrain_predictor(corpus * 3, np.arange(24, dtype=float) % 5, tmp_path / "p",
                              PredictorConfig(embedding=8, hidden=8, dense=8), epochs=1,
                              randomize=True, log=lambda t: None)
    assert pred["randomize"] and np.isfinite(pred["history"][0]["held_r2_randomized"])
