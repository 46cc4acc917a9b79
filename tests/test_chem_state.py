"""The state of a partial SMILES: grammar features on hand-written prefixes, the three designs."""

import numpy as np
import pytest

pytest.importorskip("rdkit")

from sreinforce.chem.grammar import FEATURES, NUMERIC, GrammarTracker
from sreinforce.chem.molecules import FP_BITS, parse
from sreinforce.chem.state import DESIGNS, StateTracker, feature_names, prefix_states


@pytest.fixture(scope="module")
def corpus():
    from sreinforce.chem.vocab import load_corpus

    return load_corpus()


def grammar(prefix):
    g = GrammarTracker()
    for ch in prefix:
        g.push(ch)
    return dict(zip(FEATURES, g.features(parse(prefix) is not None), strict=True))


@pytest.mark.parametrize("prefix, expected", [
    ("c1ccc(", dict(open_rings=1, depth=1, atoms=4, parses=0, aromatic=1, ring_size=4,
                    ring_aromatic=1, branch_atoms=0, valence_left=2, last_lpar=1)),
    ("c1ccccc1", dict(open_rings=0, depth=0, atoms=6, parses=1, valence_left=1, ring_size=0,
                      last_1=1)),
    ("CC(=O", dict(depth=1, atoms=3, valence_left=0, branch_atoms=1, parses=0, last_O=1)),
    ("CC(=", dict(depth=1, pending_bond=2, valence_left=1, parses=0, last_eq=1)),
    ("CC(=O)", dict(depth=0, valence_left=1, last_rpar=1, parses=1)),
    ("C1CC2", dict(open_rings=2, ring_size=1, atoms=3, last_2=1)),
    ("CCl", dict(atoms=2, valence_left=0, parses=1, last_l_lower=1)),
    ("C#", dict(pending_bond=3, valence_left=1)),
    ("C#N", dict(valence_left=0, parses=1)),
    ("C[N+", dict(in_bracket=1, atoms=1, parses=0, last_plus=1)),
    ("C[N+](C)(C)C", dict(in_bracket=0, atoms=5, valence_left=3, depth=0)),
    ("c1cc[nH]", dict(atoms=4, valence_left=1, aromatic=1, open_rings=1)),
    ("CC%12CC%1", dict(open_rings=1, atoms=4)),
    ("CC%12CC%12", dict(open_rings=0, valence_left=2)),
    ("CC.O", dict(atoms=3, valence_left=2)),
    ("", dict(length=0, atoms=0, valence_left=0, last_start=1)),
])
def test_grammar_features_of_hand_written_prefixes(prefix, expected):
    f = grammar(prefix)
    assert f["length"] == len(prefix)
    for name, value in expected.items():
        assert f[name] == value, (prefix, name, f[name])
    assert sum(v for k, v in f.items() if k.startswith("last_")) == 1


def test_valence_left_at_the_end_is_rdkits_hydrogen_count(corpus):
    """On complete SMILES (not ending in a bracket atom) no ring or branch is open and the
    last atom's valence left is the hydrogens RDKit gives it."""
    checked = 0
    for s in corpus[:400]:
        mol = parse(s)
        if mol is None or s.endswith("]"):
            continue
        g = GrammarTracker()
        for ch in s:
            g.push(ch)
        f = dict(zip(NUMERIC, g.features(True), strict=False))
        assert f["open_rings"] == 0 and f["depth"] == 0, s
        assert f["valence_left"] == mol.GetAtomWithIdx(g.current.index).GetTotalNumHs(), s
        checked += 1
    assert checked > 300


def test_designs_have_their_widths_and_agree_on_the_fingerprint_part():
    s = "c1ccccc1C(=O"
    states = {d: prefix_states(s, d) for d in DESIGNS}
    assert states["fingerprint"].shape == (len(s) + 1, FP_BITS)
    assert states["grammar"].shape == (len(s) + 1, len(FEATURES))
    np.testing.assert_array_equal(states["grammar+fingerprint"],
                                  np.hstack((states["grammar"], states["fingerprint"])))
    assert len(feature_names("grammar+fingerprint")) == len(FEATURES) + FP_BITS
    tracker = StateTracker("grammar")
    for ch in s:
        tracker.push(ch)
    np.testing.assert_array_equal(tracker.vector, states["grammar"][-1])
    with pytest.raises(ValueError, match="state design"):
        StateTracker("smiles")


@pytest.mark.parametrize("prefix, allowed, refused", [
    ("", "Cc[", ">()1=%"),
    ("c1ccc(", "Cc[=#", ">)1"),             # a branch opens with an atom or a bond: C(=O)
    ("c1ccc(C", ")1=(", ">"),               # open branch and ring: no end
    ("c1ccccc1", ">(=2", ")"),              # all closed: the end is legal
    ("C1", "2=(", "1>"),                    # no ring bond from an atom to itself
    ("C=", "1C[", ">()="),                  # a bond symbol wants an atom or a ring label
    ("C[nH", "]+@H", ">()["),               # inside a bracket atom
    ("C%", "12", "C>("),                    # a two-digit ring label
    ("C", "l>(", "r]H"),                    # Cl continues C; no r after C
])
def test_grammar_mask_on_hand_written_prefixes(prefix, allowed, refused):
    from sreinforce.chem.grammar import allowed_next
    from sreinforce.chem.vocab import INDEX

    g = GrammarTracker()
    for ch in prefix:
        g.push(ch)
    ok = allowed_next(g)
    assert all(ok[INDEX[c]] for c in allowed), prefix
    assert not any(ok[INDEX[c]] for c in refused), prefix
    assert not ok[INDEX["<"]] and not ok[INDEX["\n"]]


def test_grammar_masked_samples_never_break_the_syntax():
    import torch
    from rdkit import Chem, RDLogger

    from sreinforce.chem import weights
    from sreinforce.chem.train import finished_smiles

    RDLogger.DisableLog("rdApp.*")
    model, _ = weights.generator(None)
    plain = [finished_smiles(r[m]) for r, m in zip(*model.sample(
        200, torch.Generator().manual_seed(3)), strict=True)]
    masked = [finished_smiles(r[m]) for r, m in zip(*model.sample(
        200, torch.Generator().manual_seed(3), grammar=True), strict=True)]

    def broken(smiles):
        return sum(Chem.MolFromSmiles(s, sanitize=False) is None for s in smiles if s)

    # unmasked, some 15% leave a ring or branch open (10,000 samples: 15.1%); masked, what
    # ends parses but for rare cases the mask leaves to RDKit (10,000 samples: 0.24%)
    assert broken(plain) >= 10
    assert broken(masked) <= 4 and sum(bool(s) for s in masked) >= 150
