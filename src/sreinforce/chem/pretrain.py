"""Supervised pretraining of the generator (next-token likelihood) and of the logP predictor.

Both are reproducible from their seed and step count; ``minutes`` only caps the wall time, and
the step count actually reached is recorded next to the weights.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from sreinforce.chem.generator import GeneratorConfig, StackGRU
from sreinforce.chem.generator import save as save_generator
from sreinforce.chem.predictor import LogPPredictor, PredictorConfig
from sreinforce.chem.predictor import save as save_predictor
from sreinforce.chem.vocab import decode, pad_batch
from sreinforce.distill import r2_score
from sreinforce.errors import UserError
from sreinforce.runio import write_json

Log = Callable[[str], None]


def length_batches(smiles: list[str], batch: int, rng: random.Random) -> list[list[str]]:
    """Shuffled batches of SMILES of similar length (less padding, same data each epoch)."""
    order = sorted(smiles, key=lambda s: (len(s), rng.random()))
    batches = [order[i:i + batch] for i in range(0, len(order), batch)]
    rng.shuffle(batches)
    return batches


def split(items: list, holdout: float, seed: int) -> tuple[list, list]:
    """Deterministic train / held-out split; at least one item on each side."""
    if len(items) < 2:
        raise UserError(f"need at least 2 training examples, got {len(items)}")
    idx = list(range(len(items)))
    random.Random(seed).shuffle(idx)
    n_hold = min(max(1, int(round(holdout * len(items)))), len(items) - 1)
    hold = set(idx[:n_hold])
    return ([x for i, x in enumerate(items) if i not in hold],
            [x for i, x in enumerate(items) if i in hold])


def _augmenter(smiles: list[str], max_length: int, randomize: bool, seed: int):
    """``batch -> batch``: randomised SMILES from their own seeded stream, or the identity."""
    if not randomize:
        return lambda batch: batch
    from sreinforce.chem.molecules import RandomSmiles

    rewrite, rng = RandomSmiles(smiles, max_length), random.Random(f"randomize-{seed}")
    return lambda batch: rewrite(batch, rng)


def validity(model: StackGRU, n: int, seed: int) -> float:
    from sreinforce.chem.molecules import is_valid

    ids, _ = model.sample(n, generator=torch.Generator().manual_seed(seed))
    return float(np.mean([is_valid(decode(row)) for row in ids]))


def pretrain_generator(corpus: list[str], out: Path, config: GeneratorConfig | None = None,
                       steps: int = 12000, minutes: float | None = None, batch: int = 128,
                       lr: float = 2e-3, seed: int = 0, eval_every: int = 500,
                       stop_after: int | None = None, randomize: bool = False,
                       log: Log = print) -> dict:
    """Adam with cosine decay to lr/20 over ``steps``; writes out/generator.pt + .json.

    ``stop_after`` ends training at that step with the schedule still laid out over ``steps``:
    it replays a run that ``minutes`` cut short (both are recorded in generator.json).
    ``randomize``: every training SMILES is rewritten from a random atom order each time it
    is drawn (Arus-Pous et al. 2019); the held-out NLL stays on the strings as given.
    """
    torch.manual_seed(seed)
    rng = random.Random(seed)
    train, held = split(corpus, 0.02, seed)
    model = StackGRU(config)
    augment = _augmenter(train, model.config.max_length, randomize, seed)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(s, steps) / steps)))
    held_ids, held_mask = (torch.from_numpy(a) for a in pad_batch(held))
    start, step, history, queue = time.time(), 0, [], []
    out.mkdir(parents=True, exist_ok=True)

    def evaluate() -> dict:
        model.eval()
        with torch.no_grad():
            held_nll = float(model.nll(held_ids, held_mask))
        row = {"step": step, "minutes": (time.time() - start) / 60, "held_nll": held_nll,
               "valid": validity(model, 200, seed + step)}
        model.train()
        history.append(row)
        log(f"generator step {step}: held-out nll {held_nll:.3f}, valid {row['valid']:.1%}, "
            f"{row['minutes']:.1f} min")
        return row

    while step < min(steps, stop_after or steps):
        if minutes is not None and time.time() - start > 60 * minutes:
            log(f"time limit of {minutes} min reached at step {step}")
            break
        if not queue:
            queue = length_batches(train, batch, rng)
        ids, mask = (torch.from_numpy(a) for a in pad_batch(augment(queue.pop())))
        loss = model.nll(ids, mask)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        step += 1
        if step % eval_every == 0:
            evaluate()
            save_generator(model, out / "generator.pt", {"steps": step, "seed": seed})
    final = history[-1] if history and history[-1]["step"] == step else evaluate()
    meta = {"steps": step, "steps_planned": steps, "seed": seed, "batch": batch, "lr": lr,
            "randomize": randomize, "corpus_size": len(corpus), "train_size": len(train),
            "minutes": final["minutes"], "config": model.config.to_dict(), "history": history}
    save_generator(model, out / "generator.pt", {"steps": step, "seed": seed})
    write_json(out / "generator.json", meta)
    return meta


def pretrain_predictor(smiles: list[str], labels: np.ndarray, out: Path,
                       config: PredictorConfig | None = None, epochs: int = 30,
                       minutes: float | None = None, batch: int = 128, lr: float = 2e-3,
                       seed: int = 0, label_name: str = "crippen", randomize: bool = False,
                       log: Log = print) -> dict:
    """MSE regression on a 90/10 split, Adam with cosine decay to lr/20 over ``epochs``;
    the held-out R2 and RMSE are recorded after every epoch (and, with ``randomize``, which
    trains on randomised SMILES as the generator does, the R2 on randomised held-out strings)."""
    torch.manual_seed(seed)
    rng = random.Random(seed)
    pairs = list(zip(smiles, labels.tolist(), strict=True))
    train, held = split(pairs, 0.1, seed)
    augment = _augmenter([s for s, _ in train], 100, randomize, seed)
    held_random = (_augmenter([s for s, _ in held], 100, True, seed + 1)([s for s, _ in held])
                   if randomize else None)
    mean, std = float(np.mean([y for _, y in train])), float(np.std([y for _, y in train]))
    model = LogPPredictor(config, mean=mean, std=std)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    total = epochs * math.ceil(len(train) / batch)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(s, total) / total)))
    start, history, step = time.time(), [], 0
    out.mkdir(parents=True, exist_ok=True)
    held_y = np.array([y for _, y in held])
    for epoch in range(1, epochs + 1):
        if minutes is not None and time.time() - start > 60 * minutes:
            log(f"time limit of {minutes} min reached after epoch {epoch - 1}")
            break
        model.train()
        by_len = length_batches([s for s, _ in train], batch, rng)
        label_of = dict(train)
        for chunk in by_len:
            y = torch.tensor([(label_of[s] - mean) / std for s in chunk])
            loss = torch.mean((model.normalised(augment(chunk)) - y) ** 2)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            sched.step()
            step += 1
        pred = model.predict([s for s, _ in held])
        rmse = float(np.sqrt(np.mean((pred - held_y) ** 2)))
        r2 = r2_score(held_y, pred)
        row = {"epoch": epoch, "minutes": (time.time() - start) / 60,
               "held_rmse": rmse, "held_r2": r2}
        if held_random is not None:
            row["held_r2_randomized"] = r2_score(held_y, model.predict(held_random))
        history.append(row)
        log(f"predictor epoch {epoch}: held-out RMSE {rmse:.3f}, R2 {r2:.3f}"
            + (f", R2 on randomised SMILES {row['held_r2_randomized']:.3f}"
               if held_random is not None else ""))
    meta = {"labels": label_name, "epochs": len(history), "epochs_planned": epochs,
            "randomize": randomize,
            "schedule": "cosine to lr/20", "lr": lr, "seed": seed, "n": len(pairs),
            "held_rmse": history[-1]["held_rmse"], "held_r2": history[-1]["held_r2"],
            "config": model.config.to_dict(), "history": history}
    save_predictor(model, out / f"predictor-{label_name}.pt", meta)
    write_json(out / f"predictor-{label_name}.json", meta)
    return meta
