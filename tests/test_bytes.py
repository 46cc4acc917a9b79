"""Same bits: short runs whose output files must not change when the code is reorganised.

The digests were recorded on main before the distillation component (issue 12) and must come
out byte for byte after it. A change that alters an output on purpose re-records them in the
same commit and says why: ``python tests/test_bytes.py`` prints the current digests.

Bytes are the same on one machine, not across machines: torch's CPU kernels (and so the
trained weights, the returns that follow and the fitted formulas) differ in their last bits
from one CPU to another. ``MACHINES`` holds one digest set per machine the project has run
on; a run must equal the set of one of them. On 2026-12-18 the code of e26e775 and of the
commit that added the second set gave the second set's digests on that day's machine (AMD
EPYC, torch CPU capability AVX2), where the first set was recorded on the machine of the
sessions before.
Wall-clock columns and fields (timing.csv, ``seconds``, ``wall_seconds``, ``sr_seconds``,
``sr_wait_seconds``, ``fit_seconds``) are left out; everything else is hashed.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import sys
from pathlib import Path

import pytest
import torch

from sreinforce.cli import main

SHORT_SR = ["--episodes", "40", "--sr-start", "10", "--sr-every", "5", "--is-start", "15",
            "--is-stop", "40", "--sr-population", "100", "--sr-generations", "3",
            "--sr-warm-population", "50", "--sr-warm-generations", "2", "--eval-episodes", "2",
            "--checkpoint-every", "0", "--quiet"]
RUNS = {
    "reinforce": ["train", "--preset", "cartpole", "--algo", "reinforce", "--episodes", "40",
                  "--eval-episodes", "2", "--seed", "1", "--quiet"],
    "reinforce-value": ["train", "--preset", "cartpole", "--algo", "reinforce", "--episodes",
                        "40", "--eval-episodes", "2", "--seed", "2", "--baseline", "value",
                        "--normalize-returns", "--ent-coef", "0.01", "--anneal-ent",
                        "--anneal-lr", "--lr", "3e-3", "--quiet"],
    "s-reinforce-inline": ["train", "--preset", "demo", "--seed", "3", "--sr-sync", *SHORT_SR],
    "s-reinforce-worker": ["train", "--preset", "demo", "--seed", "3", *SHORT_SR],
    "s-reinforce-gaussian": ["train", "--env", "Pendulum-v1", "--algo", "s-reinforce",
                             "--max-episode-steps", "60", "--hidden", "16", "--seed", "4",
                             "--sr-window", "2", "--sr-sync", *SHORT_SR],
}
CLOCK = {"seconds", "wall_seconds", "sr_seconds", "sr_wait_seconds", "fit_seconds",
         "finetune_seconds", "total_seconds"}
EXPECTED = {
    "reinforce": {
        "metrics.csv": "a5720f63dfc94471",
        "model.pt": "c4dc36fb3633cf3f",
        "summary.json": "ce174c5b1c6e04f7",
    },
    "reinforce-value": {
        "metrics.csv": "ed3ff737be0bcdc5",
        "model.pt": "bdf4c8f63d0a549e",
        "summary.json": "eb53a05ed3015723",
    },
    "s-reinforce-inline": {
        "metrics.csv": "eaf246c67ac34b69",
        "model.pt": "d37051b51f7a2ca0",
        "summary.json": "6f87507292224abe",
        "policy.json": "d647f4861bfb41c6",
        "sr_fits.csv": "32b2d8211aa7d448",
    },
    "s-reinforce-worker": {
        "metrics.csv": "eaf246c67ac34b69",
        "model.pt": "d37051b51f7a2ca0",
        "summary.json": "6f87507292224abe",
        "policy.json": "d647f4861bfb41c6",
        "sr_fits.csv": "32b2d8211aa7d448",
    },
    "s-reinforce-gaussian": {
        "metrics.csv": "0f0377e9c49b5b85",
        "model.pt": "909890bf5cbf9c2a",
        "summary.json": "8667b2500ceeead3",
        "policy.json": "0b77fee29b883690",
        "sr_fits.csv": "9c2d42554015f0a6",
    },
}
EXPECTED["chem-s-release"] = {
    "iterations.csv": "be4a5cfd24121c0a",
    "formulas.json": "baec938d0d71d569",
    "samples_after.csv": "aab020ced3d33303",
}
"""chem-s-release recorded again for this machine's kind on 2026-12-20 (twelfth session: AMD
EPYC with AVX-512, where every other digest of this set still holds), after the packed
passes: the code of 806301c and of the commit that recorded it give these digests there.
samples_after.csv is the AVX2 machine's too (sampling is bitwise the same); the teacher
forcing behind iterations.csv and formulas.json differs in its last bits between the two."""


EXPECTED_AVX2 = {
    "reinforce": {
        "metrics.csv": "fa69ea3cd15295da",
        "model.pt": "0475f9758b208f31",
        "summary.json": "ce174c5b1c6e04f7"
    },
    "reinforce-value": {
        "metrics.csv": "55dd5101bccf5572",
        "model.pt": "f13d455dc8749837",
        "summary.json": "eb53a05ed3015723"
    },
    "s-reinforce-inline": {
        "metrics.csv": "56a9d6c933d55b40",
        "model.pt": "541cf98e9dd5cae0",
        "summary.json": "6f87507292224abe",
        "policy.json": "c7e0d7d0ccac5e17",
        "sr_fits.csv": "932e25fc2d69bcba"
    },
    "s-reinforce-worker": {
        "metrics.csv": "56a9d6c933d55b40",
        "model.pt": "541cf98e9dd5cae0",
        "summary.json": "6f87507292224abe",
        "policy.json": "c7e0d7d0ccac5e17",
        "sr_fits.csv": "932e25fc2d69bcba"
    },
    "s-reinforce-gaussian": {
        "metrics.csv": "3fa41246ecbdb3ef",
        "model.pt": "53b6c6f80129da82",
        "summary.json": "6b86273488350b11",
        "policy.json": "0055a0577da3eb6c",
        "sr_fits.csv": "3c9b873c819108bb"
    },
    "chem-s-release": {
        "iterations.csv": "9182f6b19e410892",
        "formulas.json": "47fb8af3d541fca3",
        "samples_after.csv": "aab020ced3d33303"
    }
}
"""chem-s-release re-recorded on 2026-12-20 (AMD EPYC, AVX2) on purpose: teacher forcing now
runs only the rows still unpadded at each step (`StackGRU.forward` with ``steps``, 2.5x less
work), and torch's vectorised kernels round a batch's tail elements differently, so logits
differ from the full-batch pass in their last bits (<1e-5); sampling is bitwise unchanged
(tests/test_chem_packed.py), and so are this run's sampled molecules (samples_after.csv).
The first machine's chem digests cannot be re-recorded here."""
EXPECTED["checkpoint-resumed"] = {k: EXPECTED["s-reinforce-inline"][k]
                                  for k in ("metrics.csv", "policy.json", "model.pt")}
EXPECTED_AVX2["checkpoint-resumed"] = {"metrics.csv": "9f9aac338bbc2f50",
                                       "policy.json": "f53a8d3afdf98134",
                                       "model.pt": "5dc35c3fe4c701bc"}
"""Recorded 2026-12-18 on an AMD EPYC, torch 2.13.0 CPU capability AVX2. The checkpoint of
tests/data was written on the first machine: resumed on another one, its last 16 episodes are
that machine's arithmetic, so it ends as neither machine's uninterrupted run."""
MACHINES = {"sessions 1-5 (to 2026-12-15)": EXPECTED, "AMD EPYC, AVX2 (2026-12-18)": EXPECTED_AVX2}


def _known(name: str, found: dict[str, str]) -> bool:
    """The digests equal those of one recorded machine (keys of ``found`` only)."""
    return any(found == {k: m[name][k] for k in found} for m in MACHINES.values() if name in m)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _without_clock(obj):
    if isinstance(obj, dict):
        return {k: _without_clock(v) for k, v in obj.items() if k not in CLOCK}
    if isinstance(obj, list):
        return [_without_clock(v) for v in obj]
    return obj


def _csv_without_clock(path: Path) -> bytes:
    rows = list(csv.reader(io.StringIO(path.read_text())))
    keep = [i for i, name in enumerate(rows[0]) if name not in CLOCK]
    return "\n".join(",".join(row[i] for i in keep) for row in rows).encode()


def _tensors(path: Path) -> bytes:
    state = torch.load(path, weights_only=True)
    return b"".join(k.encode() + state[k].numpy().tobytes() for k in sorted(state))


def run_digests(out: Path, name: str) -> dict[str, str]:
    run_dir = out / name
    assert main([*RUNS[name], "--out", str(run_dir)]) == 0
    found = {"metrics.csv": _digest((run_dir / "metrics.csv").read_bytes()),
             "model.pt": _digest(_tensors(run_dir / "model.pt")),
             "summary.json": _digest(json.dumps(_without_clock(json.loads(
                 (run_dir / "summary.json").read_text())), sort_keys=True).encode())}
    for extra in ("policy.json", "sr_fits.csv"):
        if (run_dir / extra).exists():
            found[extra] = _digest((run_dir / extra).read_bytes())
    if "s-reinforce" in name:  # the schedule reached the IS window: both losses are covered
        assert (run_dir / "metrics.csv").read_text().count(",sym,") == 6
    return found


def chem_digests(out: Path) -> dict[str, str]:
    """S-ReLeaSE on the shipped weights, tiny: iteration rows and formulas."""
    from sreinforce.chem.config import ReleaseConfig
    from sreinforce.chem.run import run

    config = ReleaseConfig(algo="s-release", n_iterations=3, n_policy=2, n_policy_replay=4,
                           n_to_generate=16, eval_n=16, formula_n=16, fcd_n=8, sr_start=1,
                           sr_every=1, is_start=2, sr_population=20, sr_generations=2,
                           max_tries=3, sr_sync=True)
    run(config, out / "chem", log=lambda _: None)
    formulas = _without_clock(json.loads((out / "chem" / "formulas.json").read_text()))
    return {"iterations.csv": _digest(_csv_without_clock(out / "chem" / "iterations.csv")),
            "formulas.json": _digest(json.dumps(formulas, sort_keys=True).encode()),
            "samples_after.csv": _digest((out / "chem" / "samples_after.csv").read_bytes())}


@pytest.mark.parametrize("name", list(RUNS))
def test_control_runs_are_byte_identical(name, tmp_path):
    found = run_digests(tmp_path, name)
    assert set(found) == set(EXPECTED[name]) and _known(name, found), found


def test_worker_and_inline_digests_agree():
    for m in MACHINES.values():
        assert m["s-reinforce-worker"] == m["s-reinforce-inline"]


def test_a_checkpoint_written_before_the_distiller_resumes_to_the_same_bytes(tmp_path):
    """tests/data/checkpoint-0.1.0: the s-reinforce-inline run (with --checkpoint-every 12)
    killed at episode 26 by main before issue 12, its checkpoint at 24 holding the formula
    in the old form and fit 20 in flight. Resumed now on the machine that wrote it, it ends as
    the uninterrupted run; elsewhere as that machine's recorded resumption."""
    import shutil

    run_dir = tmp_path / "old"
    shutil.copytree(Path(__file__).parent / "data" / "checkpoint-0.1.0", run_dir)
    assert main(["train", "--resume", str(run_dir), "--quiet"]) == 0
    found = {"metrics.csv": _digest((run_dir / "metrics.csv").read_bytes()),
             "policy.json": _digest((run_dir / "policy.json").read_bytes()),
             "model.pt": _digest(_tensors(run_dir / "model.pt"))}
    # sr_fits.csv is left out: its rows up to episode 24 were written by the old code, whose
    # formula column printed constants unfolded (issue 14 folds them for display only)
    assert _known("checkpoint-resumed", found), found


def test_chem_s_release_is_byte_identical(tmp_path):
    pytest.importorskip("rdkit")
    found = chem_digests(tmp_path)
    assert _known("chem-s-release", found), found


if __name__ == "__main__":  # print the digests of the current code, to re-record them
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        digests = {name: run_digests(Path(tmp), name) for name in RUNS}
        digests["chem-s-release"] = chem_digests(Path(tmp))
    json.dump(digests, sys.stdout, indent=4)
    print()
