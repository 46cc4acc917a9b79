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
writes the same bytes as one that computes the evaluation. Files are written to a temporary
name and renamed, so concurrent runs never read half an entry.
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
