"""Command-line front end: a thin layer over the Python API.

User errors print one line, ``sreinforce: <what to do>``, and exit with code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sreinforce.config import PRESET_NOTES, PRESETS, Config, from_preset
from sreinforce.errors import Interrupted, UserError

_TUPLE_TYPES = {"hidden": int, "sr_functions": str}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + error
        raise UserError(f"{message} (see 'sreinforce {self.prog.split()[-1]} --help')"
                        if " " in self.prog else message)


def _tuple_of(kind: type, name: str):
    def parse(text: str) -> tuple:
        try:
            return tuple(kind(x) for x in text.split(",") if x.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{name} wants a comma-separated list of "
                                             f"{kind.__name__}, got '{text}'") from None
    return parse


def _json_dict(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc.msg}): {text}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"wants a JSON object, got {text}")
    return value


def add_config_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per Config field; only flags given on the command line override."""
    for f in dataclasses.fields(Config):
        if f.name == "preset":
            continue
        flag = "--" + f.name.replace("_", "-")
        kw: dict[str, Any] = {"dest": f.name, "default": argparse.SUPPRESS,
                              "help": f.metadata.get("help")}
        default = f.default if f.default is not dataclasses.MISSING else None
        if f.name in _TUPLE_TYPES:
            kw["type"] = _tuple_of(_TUPLE_TYPES[f.name], f.name)
        elif f.name == "env_kwargs":
            kw["type"] = _json_dict
        elif isinstance(default, bool):
            kw["action"] = argparse.BooleanOptionalAction
        elif isinstance(default, (int, float)):
            kw["type"] = type(default)
        parser.add_argument(flag, **kw)
    parser.add_argument("--no-is", dest="use_is", action="store_false", default=argparse.SUPPRESS,
                        help="distillation only: never sample from the formula (the ablation)")


def resolve_config(args: argparse.Namespace) -> Config:
    fields = {f.name for f in dataclasses.fields(Config)}
    overrides = {k: v for k, v in vars(args).items() if k in fields}
    if args.preset:
        return from_preset(args.preset, **overrides).validate()
    return Config(**overrides).validate()


def _default_out(config: Config) -> Path:
    name = config.preset or config.env.split(":")[-1]
    base = Path("runs") / f"{name}-{config.algo}-seed{config.seed}"
    out, i = base, 2
    while out.exists():
        out, i = base.with_name(f"{base.name}-{i}"), i + 1
    return out


def cmd_resume(args: argparse.Namespace) -> int:
    from sreinforce.algorithms import registry
    from sreinforce.algorithms.base import load_config
    from sreinforce.runio import write_json

    run_dir = Path(args.resume)
    config = load_config(run_dir)
    names = {f.name for f in dataclasses.fields(Config)}
    given = {k: v for k, v in vars(args).items() if k in names - {"episodes", "preset"}}
    if args.preset:
        given["preset"] = args.preset
    recorded = config.to_dict()
    diffs = [f"{k} (run: {recorded[k]!r}, command line: {v!r})" for k, v in given.items()
             if json.dumps(recorded[k]) != json.dumps(list(v) if isinstance(v, tuple) else v)]
    if diffs:
        raise UserError("--resume continues with the run's own config.json; only --episodes may "
                        "change, these differ: " + "; ".join(diffs))
    agent = registry()[config.algo].resume(run_dir, episodes=vars(args).get("episodes"))
    if agent.remaining() > 0:
        agent.learn(agent.remaining(), out=run_dir, progress=not args.quiet)
    else:
        write_json(run_dir / "summary.json", agent.summary())
    _print_summary(run_dir)
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from sreinforce.algorithms import registry

    if getattr(args, "resume", None):
        return cmd_resume(args)
    config = resolve_config(args)
    agents = registry()
    if config.algo not in agents:
        raise UserError(f"algo '{config.algo}' is not available in this build")
    out = Path(args.out) if args.out else _default_out(config)
    agent = agents[config.algo](config=config)
    agent.learn(out=out, progress=not args.quiet, force=args.force)
    _print_summary(out)
    return 0


def _print_summary(out: Path) -> None:
    summary = json.loads((out / "summary.json").read_text())
    print(f"run directory: {out}")
    print(f"final_return (mean of last 50 training episodes): {summary['final_return']:.2f}")
    for key in ("nn_eval", "nn_eval_greedy", "symbolic_eval", "symbolic_eval_greedy"):
        if key in summary:
            e = summary[key]
            print(f"{key}: {e['mean']:.2f} +- {e['std']:.2f} over {e['episodes']} episodes")
    for name, formula in summary.get("expressions", {}).items():
        print(f"{name} = {formula}")


def cmd_demo(args: argparse.Namespace) -> int:
    args.preset = "demo"
    return cmd_train(args)


def cmd_presets(args: argparse.Namespace) -> int:
    for name, values in PRESETS.items():
        print(f"{name:12s} {values['env']:26s} hidden={','.join(map(str, values['hidden']))} "
              f"lr={values['lr']:g} episodes={values['episodes']}  {PRESET_NOTES[name]}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from sreinforce.algorithms.base import Agent

    agent = Agent.load(args.run_dir)
    policy = (_symbolic_file(args.run_dir, "policy.json") if args.policy == "symbolic"
              else agent.policy("nn"))
    result = agent.evaluate(args.episodes, greedy=args.greedy, policy=policy, seed=args.seed)
    if args.json:
        print(json.dumps(result))
    else:
        mode = "greedy" if args.greedy else "sampling"
        print(f"{args.policy} ({mode}): {result['mean']:.2f} +- {result['std']:.2f} over "
              f"{result['episodes']} episodes")
    return 0


def _load(run_dir: str):
    from sreinforce.algorithms.base import Agent

    return Agent.load(run_dir)


def _symbolic_file(run_dir: str, name: str):
    from sreinforce.policies.symbolic import SymbolicPolicy
    from sreinforce.runio import read_json

    path = Path(run_dir) / name
    if not path.exists():
        raise UserError(f"'{path}' does not exist: train with --algo s-reinforce "
                        "or run 'sreinforce distill' first")
    try:
        return SymbolicPolicy.from_json(read_json(path))
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(f"'{path}' is not a valid symbolic policy: {exc}") from None


def cmd_export(args: argparse.Namespace) -> int:
    policy = _symbolic_file(args.run_dir, args.policy_file)
    if args.format == "latex":
        text = policy.latex() + "\n"
    elif args.format == "python":
        text = policy.python()
    else:
        text = json.dumps(policy.to_json(), indent=2, sort_keys=True) + "\n"
    if args.output:
        from sreinforce.runio import atomic_write
        atomic_write(Path(args.output), text)
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    import os

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rgb_array needs no display
    import imageio.v2 as imageio
    import numpy as np

    from sreinforce.algorithms.rollout import rollout

    agent = _load(args.run_dir)
    policy = (_symbolic_file(args.run_dir, "policy.json") if args.policy == "symbolic"
              else agent.policy("nn"))
    env = agent._make_env(render_mode="rgb_array")
    frames = []

    class _Recorder:
        def sample(self, obs, rng):
            frames.append(env.render())
            return policy.sample(obs, rng)

        def greedy(self, obs):
            frames.append(env.render())
            return policy.greedy(obs)

    traj = rollout(env, _Recorder(), args.seed, np.random.default_rng(args.seed),
                   greedy=args.greedy)
    frames.append(env.render())
    imageio.mimsave(args.gif, frames[:: args.every], duration=1000 / 30 * args.every, loop=0)
    print(f"return {traj.ret:.2f} over {traj.length} steps; wrote {args.gif}")
    return 0


def cmd_distill(args: argparse.Namespace) -> int:
    if args.teacher is not None or args.run_dir is None:
        if args.run_dir is not None:
            raise UserError("give RUN_DIR or --teacher, not both")
        if args.teacher is None:
            raise UserError("distill needs RUN_DIR or --teacher SPEC")
        from sreinforce.imitation.cli import run

        return run(args)
    from sreinforce.algorithms.offline import distill
    from sreinforce.algorithms.s_reinforce import SReinforce
    from sreinforce.runio import write_json

    agent = SReinforce.load(args.run_dir)
    policy, report = distill(agent, episodes=20 if args.episodes is None else args.episodes)
    write_json(Path(args.run_dir) / "policy_distilled.json", policy.to_json())
    write_json(Path(args.run_dir) / "distill.json", report)
    print(policy)
    for key in ("symbolic_eval", "symbolic_eval_greedy"):
        e = report[key]
        print(f"{key}: {e['mean']:.2f} +- {e['std']:.2f} over {e['episodes']} episodes")
    print(f"wrote {Path(args.run_dir) / 'policy_distilled.json'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from sreinforce.experiments.cli import add_commands as _add_experiment_commands
    parser = _Parser(prog="sreinforce", description="Interpretable RL with S-REINFORCE.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    for name, func, text in (("train", cmd_train, "train one run"),
                             ("demo", cmd_demo, "a few-minute S-REINFORCE run on CartPole")):
        p = sub.add_parser(name, help=text)
        if name == "train":
            p.add_argument("--preset", choices=sorted(PRESETS), default=None)
        p.add_argument("--out", default=None, help="run directory (default: runs/<name>-...)")
        p.add_argument("--force", action="store_true", help="overwrite an existing run in --out")
        if name == "train":
            p.add_argument("--resume", metavar="DIR", default=None,
                           help="continue DIR from its last checkpoint (--episodes may extend it)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        add_config_flags(p)
        p.set_defaults(func=func)

    p = sub.add_parser("presets", help="list presets and their key settings")
    p.set_defaults(func=cmd_presets)

    p = sub.add_parser("evaluate", help="evaluate a trained run on fresh episodes")
    p.add_argument("run_dir")
    p.add_argument("--policy", choices=("nn", "symbolic"), default="nn")
    p.add_argument("--greedy", action="store_true", help="argmax / mean action")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0, help="seed of the sampling RNG")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("export", help="export the symbolic policy")
    p.add_argument("run_dir")
    p.add_argument("--format", choices=("latex", "python", "json"), default="python")
    p.add_argument("--policy-file", default="policy.json",
                   help="policy.json (online) or policy_distilled.json (offline)")
    p.add_argument("--output", default=None, help="file to write (default: stdout)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("play", help="render one episode to a GIF")
    p.add_argument("run_dir")
    p.add_argument("--policy", choices=("nn", "symbolic"), default="symbolic")
    p.add_argument("--greedy", action="store_true")
    p.add_argument("--gif", required=True)
    p.add_argument("--seed", type=int, default=0, help="env seed of the episode")
    p.add_argument("--every", type=int, default=2, help="keep every Nth frame")
    p.set_defaults(func=cmd_play)

    p = sub.add_parser("distill", help="fit formulas offline on states of the trained NN "
                       "(RUN_DIR), or distil any teacher with DAgger (--teacher)")
    p.add_argument("run_dir", nargs="?")
    p.add_argument("--episodes", type=int, default=None, help="NN rollouts to collect states "
                   "(RUN_DIR: 20), rollouts per DAgger round (--teacher: 10)")
    from sreinforce.imitation.cli import add_flags as _add_distill_flags
    _add_distill_flags(p)
    p.set_defaults(func=cmd_distill)
    from sreinforce.chem.cli import add_commands as _add_chem_commands
    _add_chem_commands(sub)
    _add_experiment_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except UserError as exc:
        print(f"sreinforce: {exc}", file=sys.stderr)
        return 130 if isinstance(exc, Interrupted) else 2
    except KeyboardInterrupt:
        print("sreinforce: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
