"""A cache of the "before" evaluation of ``chem train`` (``--eval-cache DIR``).

A grid that runs ReLeaSE and S-ReLeaSE on the same seeds evaluates the same pretrained
generator, with the same random stream, once per run: the same 10,000 molecules, the same
metrics (about a minute a run on 2 cores). The cache keeps one file per evaluation, named by a
SHA-256 digest of everything the evaluation depends on:

- the bytes of the generator and predictor weight files and of the corpus;
- the config fields it reads (seed, eval_n, grammar_mask, fcd_n, the logP window and the
  rewards of ``mean_reward``);
- the source of the ``sreinforce.chem`` package and the versions of torch, RDKit, numpy and
  fcd, so that changed code or libraries never read an old entry.

An entry holds the metrics, the per-molecule rows and the state of the evaluation's random
generator after sampling (the run's monitor draws on from it), so a run that reads the cache
writes the same bytes as one that computes the evaluation.

The cache also keeps the fine-tuning a ReLeaSE run shares with the S-ReLeaSE run of the same
config: the iterations before S-ReLeaSE's first formula-sampled step (`train.shared_iterations`,
14 of 50 with the defaults) are the same numbers in both, since the fits before it only read
the batches. The S-ReLeaSE run stores its training state after them (``<key>.shared.pt``:
weights, optimiser, every random stream, the reward memories and anchor stream, the rows so
far; tensors and plain data, read with ``torch.load(weights_only=True)``), named by a digest
of the before evaluation's key, every config field that the ReLeaSE loop reads and the shared
count; a ReLeaSE run that finds it goes on from there. Either run may go first: a ReLeaSE run
that finds no entry computes every iteration. Files are written to a temporary name and
renamed, so concurrent runs never read half an entry.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import torch

from sreinforce.chem.config import ReleaseConfig
from sreinforce.errors import UserError

FIELDS = ("seed", "eval_n", "grammar_mask", "fcd_n", "logp_low", "logp_high", "reward_in",
          "reward_out", "reward_invalid", "predictor")


#: Fields only S-ReLeaSE reads (its formulas, fits and IS steps), left out of the shared key.
S_RELEASE_ONLY = ("algo", "formula_n", "is_clip", "state", "sr_backend", "sr_polish",
                  "sr_population", "sr_generations", "sr_tournament", "sr_p_crossover",
                  "sr_p_subtree", "sr_p_hoist", "sr_p_point", "sr_parsimony", "sr_functions",
                  "sr_max_length", "sr_start", "sr_every", "is_start", "sr_sync", "sr_bounds",
                  "sr_molecules", "sr_masked_targets", "final_fits", "final_fit_generations",
                  "final_fit_molecules", "final_dagger", "final_dagger_molecules",
                  "final_combine", "final_combine_passes")


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@lru_cache(maxsize=1)
def _code_digest() -> str:
    import numpy
    import rdkit

    h = hashlib.sha256()
    pkg = Path(__file__).parent
    for p in sorted(pkg.glob("*.py")):
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    try:
        import fcd
        fcd_version = getattr(fcd, "__version__", "present")
    except ImportError:
        fcd_version = None
    versions = [torch.__version__, rdkit.__version__, numpy.__version__, fcd_version]
    h.update(json.dumps(versions).encode())
    return h.hexdigest()


def key(config: ReleaseConfig, generator: Path, predictor: Path, corpus: tuple[str, ...]
        ) -> str:
    """The entry's name: digest of the inputs of the before evaluation (module docstring)."""
    parts = {"fields": {f: getattr(config, f) for f in FIELDS},
             "generator": _file_digest(generator), "predictor": _file_digest(predictor),
             "corpus": hashlib.sha256("\n".join(corpus).encode()).hexdigest(),
             "code": _code_digest()}
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]


def _directory(root: str | Path) -> Path:
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise UserError(f"--eval-cache {root} is a file; give a directory")
    root.mkdir(parents=True, exist_ok=True)
    return root


def load(root: str | Path, name: str) -> tuple[dict, list[dict], torch.Tensor] | None:
    """(metrics, rows, generator state) of entry ``name``, or None when absent."""
    path = _directory(root) / f"{name}.json"
    if not path.is_file():
        return None
    try:
        entry = json.loads(path.read_text())
        state = torch.frombuffer(bytearray(base64.b64decode(entry["rng_state"])),
                                 dtype=torch.uint8)
        return entry["metrics"], entry["rows"], state
    except (ValueError, KeyError, TypeError) as e:
        raise UserError(f"eval cache entry {path} is unreadable ({e}); delete it") from e


def store(root: str | Path, name: str, metrics: dict[str, Any], rows: list[dict],
          state: torch.Tensor) -> Path:
    """Write entry ``name`` atomically; returns its path."""
    path = _directory(root) / f"{name}.json"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"metrics": metrics, "rows": rows,
                               "rng_state": base64.b64encode(state.numpy().tobytes()).decode()}))
    os.replace(tmp, path)
    return path


def shared_key(config: ReleaseConfig, before_key: str) -> str:
    """The shared fine-tuning entry's name (module docstring)."""
    from sreinforce.chem.config import config_dict
    from sreinforce.chem.train import shared_iterations

    fields = {k: v for k, v in config_dict(config).items() if k not in S_RELEASE_ONLY}
    parts = {"before": before_key, "fields": fields, "shared": shared_iterations(config)}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()
                          ).hexdigest()[:32]


def load_shared(root: str | Path, name: str) -> dict[str, Any] | None:
    """The training state of shared entry ``name``, or None when absent."""
    path = _directory(root) / f"{name}.shared.pt"
    if not path.is_file():
        return None
    try:
        return torch.load(path, weights_only=True)
    except Exception as e:  # a torn or foreign file: torch raises several kinds
        raise UserError(f"eval cache entry {path} is unreadable ({e}); delete it") from e


def store_shared(root: str | Path, name: str, state: dict[str, Any]) -> Path:
    """Write shared entry ``name`` atomically; returns its path."""
    path = _directory(root) / f"{name}.shared.pt"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)
    return path
