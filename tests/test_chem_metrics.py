"""Benchmark metrics on small hand-checked sets, the diversity filter's bucket rule, drawing."""

import numpy as np
import pytest

pytest.importorskip("rdkit")

from rdkit import DataStructs
from rdkit.Chem import rdFingerprintGenerator

from sreinforce.chem import metrics
from sreinforce.chem.molecules import parse


def tanimoto(a, b):
    gen = rdFingerprintGenerator.GetMorganGenerator(radius=2, fpSize=1024)
    fa, fb = gen.GetFingerprint(parse(a)), gen.GetFingerprint(parse(b))
    return DataStructs.TanimotoSimilarity(fa, fb)


def test_internal_diversity_is_one_minus_mean_tanimoto_with_self_pairs():
    assert metrics.internal_diversity(["CCO", "OCC"]) == pytest.approx(0.0)
    t = tanimoto("CCO", "c1ccccc1O")
    assert 0 < t < 1
    # pairs (a,a) (a,b) (b,a) (b,b): 1 - (2 + 2t) / 4
    assert metrics.internal_diversity(["CCO", "c1ccccc1O"]) == pytest.approx((1 - t) / 2)
    three = ["CCO", "c1ccccc1O", "CCN"]
    sims = [[tanimoto(a, b) for b in three] for a in three]
    assert metrics.internal_diversity(three, chunk=2) == pytest.approx(1 - np.mean(sims))


def test_scaffold_share_counts_distinct_murcko_scaffolds():
    # toluene, phenol -> benzene; cyclohexanol -> cyclohexane; two acyclic -> ''
    mols = ["Cc1ccccc1", "Oc1ccccc1", "OC1CCCCC1", "CCO", "CCCN"]
    assert [metrics.scaffold(s) for s in mols] == ["c1ccccc1", "c1ccccc1", "C1CCCCC1", "", ""]
    assert metrics.scaffold_share(mols) == pytest.approx(3 / 5)
    assert metrics.scaffold_share([]) == 0.0


def test_validity_and_unique_at_k_count_duplicates_as_moses():
    corpus = frozenset({"CCO"})
    samples = ["CCO", "OCC", "C1CC", "c1ccccc1", "", "CCN"]
    m = metrics.benchmark(samples, corpus)
    assert m["n"] == 6 and m["n_valid"] == 4 and m["validity"] == pytest.approx(4 / 6)
    # valid canonical: CCO, CCO, c1ccccc1, CCN -> 3 distinct of 4
    assert m["unique_1k"] == pytest.approx(3 / 4) and m["unique_10k"] == pytest.approx(3 / 4)
    assert metrics.unique_at(["A", "A", "B"], 2) == 0.5
    assert m["novelty"] == pytest.approx(2 / 3)
    assert m["fcd"] is None and 1 <= m["sa_mean"] <= 10 and 0 < m["qed_mean"] < 1


def test_drawing_writes_a_non_empty_png(tmp_path):
    from sreinforce.chem.report import draw_grid

    path = tmp_path / "grid.png"
    assert draw_grid(path, ["C1CC", "c1ccccc1O", "CCN", "", "CC(=O)O"], n=2) == 2
    assert path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert draw_grid(tmp_path / "none.png", ["C1CC"]) == 0 and not (tmp_path / "none.png").exists()
