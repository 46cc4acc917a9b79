"""``sreinforce chem pretrain|train``: the ReLeaSE scenario. RDKit is imported only when run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sreinforce.errors import UserError


def _threads() -> None:
    import torch

    torch.set_num_threads(1)


def _labels(kind: str, corpus: list[str]) -> tuple[list[str], object]:
    import numpy as np

    from sreinforce.chem.molecules import crippen_logp
    from sreinforce.chem.vocab import in_alphabet, read_experimental_labels

    if kind == "crippen":
        values = [crippen_logp(s) for s in corpus]
        pairs = [(s, v) for s, v in zip(corpus, values, strict=True) if v is not None]
    else:
        pairs = [(s, v) for s, v in read_experimental_labels() if in_alphabet(s) and len(s) <= 100]
    return [s for s, _ in pairs], np.array([v for _, v in pairs])


def cmd_pretrain(args: argparse.Namespace) -> int:
    _threads()
    from sreinforce.chem.generator import GeneratorConfig
    from sreinforce.chem.pretrain import pretrain_generator, pretrain_predictor
    from sreinforce.chem.vocab import load_corpus

    out = Path(args.out)
    corpus = load_corpus(args.corpus)
    print(f"corpus: {len(corpus)} SMILES", flush=True)
    log = lambda text: print(text, flush=True)  # noqa: E731
    if args.model in ("generator", "all"):
        config = GeneratorConfig(hidden=args.hidden, stack_width=args.stack_width,
                                 stack_depth=args.stack_depth)
        meta = pretrain_generator(corpus, out, config, steps=args.steps, minutes=args.minutes,
                                  batch=args.batch, seed=args.seed,
                                  stop_after=args.stop_after, log=log)
        print(f"generator: {meta['steps']} steps, {meta['history'][-1]['valid']:.1%} valid, "
              f"written to {out / 'generator.pt'}")
    if args.model in ("predictor", "all"):
        for kind in args.labels:
            smiles, y = _labels(kind, corpus)
            meta = pretrain_predictor(smiles, y, out, epochs=args.epochs, seed=args.seed,
                                      minutes=args.predictor_minutes, label_name=kind, log=log)
            print(f"predictor ({kind}): held-out R2 {meta['held_r2']:.3f}, "
                  f"RMSE {meta['held_rmse']:.3f}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    _threads()
    from sreinforce.chem.train import ReleaseConfig, run

    config = ReleaseConfig(**{k: v for k, v in vars(args).items()
                              if k in ReleaseConfig.__dataclass_fields__ and v is not None})
    summary = run(config, Path(args.out), generator=args.generator, compare=args.compare)
    print(json.dumps({k: summary[k] for k in ("algo", "final_reward", "after")}, indent=1))
    print(f"run directory: {args.out}")
    return 0


def add_commands(sub) -> None:
    """Add ``chem`` with ``pretrain`` and ``train`` to the main parser's subcommands."""
    chem = sub.add_parser("chem", help="ReLeaSE molecule generation (needs sreinforce[chem])")
    chem_sub = chem.add_subparsers(dest="chem_command", required=True,
                                   parser_class=type(chem))

    p = chem_sub.add_parser("pretrain", help="pretrain the generator and/or logP predictor")
    p.add_argument("--model", choices=("generator", "predictor", "all"), default="all")
    p.add_argument("--corpus", default=None,
                   help="SMILES file (first column); default: rdkit's embedded sets")
    p.add_argument("--out", default="runs/chem-pretrain")
    p.add_argument("--steps", type=int, default=12000, help="generator optimiser steps")
    p.add_argument("--minutes", type=float, default=None, help="wall-time cap of the generator")
    p.add_argument("--stop-after", type=int, default=None,
                   help="stop the generator at this step (replays a run --minutes cut short)")
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--stack-width", type=int, default=16)
    p.add_argument("--stack-depth", type=int, default=64)
    p.add_argument("--labels", nargs="+", choices=("crippen", "experimental"),
                   default=["crippen", "experimental"])
    p.add_argument("--epochs", type=int, default=30, help="predictor epochs")
    p.add_argument("--predictor-minutes", type=float, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_guarded(cmd_pretrain))

    p = chem_sub.add_parser("train", help="fine-tune the generator with ReLeaSE or S-ReLeaSE")
    p.add_argument("--algo", choices=("release", "s-release"), default="release")
    p.add_argument("--out", required=True)
    p.add_argument("--generator", default=None, help="generator.pt (default: shipped weights)")
    p.add_argument("--predictor", choices=("crippen", "experimental"), default="crippen",
                   help="which shipped predictor gives the reward")
    p.add_argument("--compare", default=None,
                   help="run directory of the other algo: plot both reward curves")
    p.add_argument("--n-iterations", type=int, default=50)
    p.add_argument("--n-policy", type=int, default=15)
    p.add_argument("--n-policy-replay", type=int, default=10)
    p.add_argument("--n-to-generate", type=int, default=1000)
    p.add_argument("--gamma", type=float, default=0.97)
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate")
    p.add_argument("--baseline", choices=("none", "mean"), default=None,
                   help="none: ReLeaSE's weights R*gamma^t; mean: subtract the batch mean reward")
    p.add_argument("--reward-out", type=float, default=None,
                   help="reward of a valid molecule outside the logP range (default 1, "
                        "ReLeaSE's; 0 makes it resampled like an invalid one)")
    p.add_argument("--max-tries", type=int, default=None,
                   help="resampling rounds before a zero-reward molecule is kept (default 20; "
                        "1 = no resampling, invalid molecules stay in the batch with reward 0)")
    p.add_argument("--kl-coef", type=float, default=None,
                   help="weight of a per-token KL penalty to the pretrained generator "
                        "(not in ReLeaSE; default 0 = off)")
    p.add_argument("--repeat-limit", type=int, default=None,
                   help="a molecule earns the in-range reward for its first N samples only, "
                        "later ones earn the out-of-range reward (memory-assisted RL; "
                        "default 0 = off)")
    p.add_argument("--anneal-lr", action="store_true", default=None,
                   help="decay the learning rate linearly to 0 over the fine-tuning steps")
    p.add_argument("--sr-generations", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_guarded(cmd_train))


def _guarded(func):
    """Turn a missing RDKit into the one-line install hint."""
    def run(args: argparse.Namespace) -> int:
        try:
            import rdkit  # noqa: F401
        except ImportError:
            raise UserError("install the chem extra: pip install sreinforce[chem]") from None
        return func(args)
    return run

