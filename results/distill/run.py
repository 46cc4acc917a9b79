"""Distil the SB3 teachers of results/distill/teachers/ and score everything on the same seeds.

    nice -n 10 python results/distill/run.py ENV_ID [ENV_ID ...]  # results/distill/ENV.json
    python results/distill/run.py --summary                        # summary.json from them

Formula, teacher and reference formula are all scored greedily on env seeds 10000..10299 (300
episodes), each reference under its own semantics (DSP's: unprotected, NaN -> 0, clip).
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from sreinforce.algorithms.select import returns
from sreinforce.envs import make_env
from sreinforce.imitation import DistillConfig, distill_teacher, load_teacher
from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Call, Const, Expression, Var
from sreinforce.symbolic.functions import FUNCTIONS

HERE = Path(__file__).resolve().parent
SEEDS = list(range(10_000, 10_300))

# env -> (teacher class, distillation settings beyond DistillConfig's defaults)
PLAN = {
    "CartPole-v1": ("ppo", dict(tune_evaluations=0)),
    "Pendulum-v1": ("sac", dict(tune_evaluations=150)),
    "MountainCarContinuous-v0": ("sac", dict(tune_evaluations=150)),
    "LunarLanderContinuous-v3": ("ppo", dict(candidates=10, tune_evaluations=100,
                                             tune_episodes=20)),
    "Acrobot-v1": ("ppo", dict(tune_evaluations=60)),
    "LunarLander-v3": ("ppo", dict(candidates=10, tune_evaluations=60)),
}

# Published formulas, prefix tokens, x1..xn = obs[0..n-1] (shared/design/ANCHORS.md).
_LLC = ["add,add,mul,0.7624715039886016,sub,sin,x3,add,add,add,add,div,add,sin,add,"
        "0.09101695879983959,0.0922444066126055,add,x2,x4,0.11289444161591844,x4,x4,x4,x4,"
        "-0.0008359813574848967,-0.12271695008045375",
        "add,add,mul,0.24326721693967257,div,div,x4,log,sin,1.019536868443063,sub,x6,x3,"
        "-0.07620830192712105,0.07787010100098943"]
REFERENCES = {
    "CartPole-v1": ("10*theta + theta_dot > 0 -> push right (DSP, continuous CartPole)",
                    "protected", ["sub,0.5,add,mul,10.0,x3,x4"]),
    "Pendulum-v1": ("DSP", "dsp", ["add,mul,-2.0,x2,div,add,mul,-8.0,x2,mul,-2.0,x3,x1"]),
    "MountainCarContinuous-v0": ("DSP", "dsp", ["div,log,cos,1.0,log,x2"]),
    "LunarLanderContinuous-v3": ("DSP", "dsp", _LLC),
    "Acrobot-v1": ("Kozax y2 + 0.375*y6 (> 0: torque +1, < 0: -1)", "protected",
                   ["neg,add,x2,mul,0.375,x6", "0.0", "add,x2,mul,0.375,x6"]),
}


def prefix(text: str, d: int) -> Expression:
    """A DSP prefix token string as an Expression over s0..s{d-1}."""
    tokens = iter(text.split(","))

    def node():
        t = next(tokens)
        if t in FUNCTIONS:
            return Call(t, tuple(node() for _ in range(FUNCTIONS[t].arity)))
        if t.startswith("x"):
            return Var(int(t[1:]) - 1)
        return Const(float(t))

    return Expression(node(), [f"s{i}" for i in range(d)])


def reference_policy(env_id: str, env) -> tuple[str, str, SymbolicPolicy, list[str]]:
    name, semantics, formulas = REFERENCES[env_id]
    d = env.observation_space.shape[0]
    exprs = [prefix(f, d) for f in formulas]
    space = env.action_space
    if hasattr(space, "n"):
        k = int(space.n)
        outputs = "remainder" if len(exprs) == k - 1 else "all"
        names = [f"pi(a{i})" for i in range(len(exprs))]
        pol = SymbolicPolicy(dict(zip(names, exprs, strict=True)), True, k, outputs=outputs,
                             semantics=semantics)
    else:
        names = [f"mu(a{i})" for i in range(len(exprs))]
        pol = SymbolicPolicy(dict(zip(names, exprs, strict=True)), False, len(exprs),
                             low=space.low.tolist(), high=space.high.tolist(),
                             semantics=semantics)
    return name, semantics, pol, [str(e) for e in exprs]


def stats(r: np.ndarray) -> dict:
    return {"mean": round(float(r.mean()), 2), "std": round(float(r.std()), 2),
            "episodes": len(r), "seeds": [SEEDS[0], SEEDS[-1]]}


def run(env_id: str, variant: str = "") -> None:
    """One env; ``variant`` 'key=value,...' overrides DistillConfig fields (own file names)."""
    algo, extra = PLAN[env_id]
    extra = dict(extra)
    for item in filter(None, variant.split(",")):
        key, _, value = item.partition("=")
        extra[key] = (value if key in ("teacher", "reuse")
                      else tuple(value.split("+")) if key == "functions"
                      else type(getattr(DistillConfig(), key))(value))
    stem = _stem(env_id, variant)
    if "teacher" in extra:  # a run directory of ours (config.json + model.pt + summary.json)
        run_dir = HERE / extra.pop("teacher")
        spec, algo = str(run_dir), json.loads((run_dir / "config.json").read_text())[
            "config"]["algo"]
        name = f"our {algo.upper()} ({run_dir.relative_to(HERE.parent.parent)})"
        teacher_seconds = json.loads((run_dir / "summary.json").read_text())["wall_seconds"]
        teacher_steps = json.loads((run_dir / "config.json").read_text())["config"][
            "total_steps"]
    else:
        spec = f"sb3:{algo}:{HERE / 'teachers' / env_id / 'model.zip'}"
        name = f"SB3 {algo.upper()} ({spec.split(':', 2)[2].split('results/')[-1]})"
        teacher_seconds = json.loads((HERE / "teachers" / env_id / "seconds.json")
                                     .read_text())["seconds"]
        teacher_steps = None
    teacher = load_teacher(spec, env_id)
    env = make_env(env_id)
    if extra.pop("reuse", "") == "final":  # the run's own --final-distill result
        policy = SymbolicPolicy.from_json(json.loads((run_dir / "distill" / "policy.json")
                                                     .read_text()))
        report = json.loads((run_dir / "distill" / "report.json").read_text())
        wall, cpu = report["seconds"], None
        extra = dict(report["config"], functions=list(report["config"]["functions"]),
                     reused=f"{run_dir.name}/distill (sreinforce train --final-distill)")
    else:
        wall, cpu = time.perf_counter(), time.process_time()
        policy, report = distill_teacher(teacher, config=DistillConfig(**extra), log=print)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    formula = returns(env, policy, SEEDS)
    out = {"teacher": name, "teacher_seconds": teacher_seconds, "teacher_steps": teacher_steps,
           "teacher_return": stats(returns(env, teacher, SEEDS)),
           "formula_return": stats(formula), "seconds": round(wall, 1),
           "cpu_seconds": None if cpu is None else round(cpu, 1), "nodes": report["nodes"],
           "formulas": [f"{k} = {e}" for k, e in policy.expressions.items()],
           "semantics": policy.semantics, "best_round": report["best_round"],
           "config": {k: v for k, v in extra.items()}}
    tuning = report["tuning"]
    if tuning is not None:
        before = SymbolicPolicy.from_json(tuning.pop("policy_before"))
        out["formula_return_before_tuning"] = stats(returns(env, before, SEEDS))
        out["formulas_before_tuning"] = [f"{k} = {e}" for k, e in before.expressions.items()]
        out["tuning"] = {k: v for k, v in tuning.items() if k != "seeds"}
    else:
        out["formula_return_before_tuning"] = out["formula_return"]
    if env_id in REFERENCES:
        name, semantics, ref, text = reference_policy(env_id, env)
        out["reference"] = {"formula": text, "source": name, "semantics": semantics,
                            "return": stats(returns(env, ref, SEEDS))}
    out["validation_return"] = report["validation_return"]
    (HERE / f"{stem}.json").write_text(json.dumps(out, indent=1) + "\n")
    (HERE / f"{stem}.policy.json").write_text(json.dumps(policy.to_json(), indent=1) + "\n")
    (HERE / f"{stem}.report.json").write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps({k: out[k] for k in ("formula_return", "formula_return_before_tuning",
                                          "teacher_return", "nodes", "seconds")}))


# env -> the variant reported. Pendulum: 'unclipped' SAC targets gave validation return -451.5
# against -941.6 for the clipped action (before tuning, seeds 50000..50029), so the other SAC
# teacher (MountainCarContinuous) was run with it directly.
# Acrobot: logits (validation -76.1) over probabilities (-76.5) and probabilities with CMA-ES on
# 60 episodes (-76.3 after tuning). MountainCar: CMA-ES on 50 episodes with step 0.3 reached
# 98.9 on its tuning seeds but 82.4 on validation, so it was not kept; both variants are the
# same formula.
# LunarLanderContinuous: the PPO mean before clipping (validation 262.6 after tuning) over the
# clipped action (249.9; its tuned constants were not kept).
# CartPole: both targets score 500 on validation; the logit formula is the smaller one.
# Second round (the PPO grid of results/ppo as teachers): per env, the grid run whose
# --final-distill formula had the best validation return (seeds 50000..50029) among its 10 runs;
# each beat the SB3-teacher variant on validation (Acrobot -74.8 vs -76.1, LunarLanderContinuous
# 264.6 vs 262.6 after tuning, Pendulum -192.5 vs -451.5, MountainCar 94.9 vs 94.4).
# Third round (the from-scratch grid of results/ppo with the presets' final-distill settings:
# VIPER weights for Acrobot, anchoring for LunarLanderContinuous, 10 rounds for Pendulum): per
# env the grid run whose final formula has the best validation return (after tuning where the
# tuned constants were kept), among its 10 runs.
# Fourth round (Pendulum): the same teacher and the preset's DAgger settings with 5x the CMA-ES
# budget (200 evaluations x 50 episodes instead of 40 x 20) and 100 validation episodes:
# validation -145.2 after tuning (100 episodes) against -169.6 (30) for its final distillation.
# Fourth round (Acrobot): the grid's final distillations redone with ppo-acrobot's 100
# validation / 30 selection episodes; by the third round's rule (best validation among the 10
# runs) S-PPO seed 1 (-73.7 on 100 episodes; the third round's PPO seed 1: -74.8 on 30).
# Fourth round (MountainCar): the third round's teacher and final-distill settings with the
# CMA-ES on 6 formula sets (--tune-candidates 6), 120 evaluations x 30 episodes, step 0.3, 100
# validation episodes: validation 99.07 against 98.55 (30 episodes) for the reuse-final row;
# the same with 200 x 20 evaluations overfitted (every tuned set below the untuned formula's
# validation, 97.0: nothing kept).
# Fifth round (MountainCar, 2026-12-18): the fourth round's teacher and settings without the
# six tuned sets, with sqrt in the function set and refinement by return (--refine-terms 17,
# all 17 terms of 2 inputs and sqrt; 30 CMA-ES evaluations each, then 3 runs of 120 from the
# best): the s1/sqrt(s1) term, validation 99.16 against the fourth round's 99.07.
CHOSEN = {"Pendulum-v1": "teacher=teachers/Pendulum-v1-s-ppo-seed0,rounds=10,beta=0.5,"
                         "population=3000,generations=40,target=unclipped,"
                         "functions=add+sub+mul+div,tune_evaluations=200,tune_episodes=50,"
                         "val_episodes=100",
          "Acrobot-v1": "teacher=teachers/Acrobot-v1-s-ppo-seed1,reuse=final",
          "CartPole-v1": "target=logits",
          "LunarLander-v3": "rounds=3,candidates=8,tune_evaluations=0",  # the only run (time)
          "LunarLanderContinuous-v3":
              "teacher=teachers/LunarLanderContinuous-v3-ppo-seed4,reuse=final",
          "MountainCarContinuous-v0":
              "teacher=teachers/MountainCarContinuous-v0-s-ppo-seed1,population=3000,"
              "generations=40,target=unclipped,functions=add+sub+mul+div+min+max+sqrt,seed=1,"
              "tune_evaluations=120,tune_episodes=30,tune_sigma=0.3,val_episodes=100,"
              "refine_terms=17,refine_evaluations=30,refine_restarts=3"}


def _stem(env_id: str, variant: str) -> str:
    """File name stem of one run: ENV or ENV.key-value.key-value (a teacher path flattened)."""
    text = variant.replace("=", "-").replace(",", ".").replace("teachers/", "").replace("/", "_")
    if len(f"{env_id}.{text}.policy.json") > 255:  # the file-name limit: named by its hash
        text = text[:80] + "." + hashlib.sha1(variant.encode()).hexdigest()[:10]
    return env_id + (f".{text}" if variant else "")


def _steps(env_id: str) -> int:
    return json.loads((HERE / "teachers" / env_id / "seconds.json").read_text())["timesteps"]


def summary() -> None:
    data = {}
    for env_id in PLAN:
        variant = CHOSEN.get(env_id, "")
        stem = _stem(env_id, variant)
        path = HERE / f"{stem}.json"
        if path.exists():
            data[env_id] = json.loads(path.read_text())
    (HERE / "summary.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    goals = {"LunarLanderContinuous-v3": 270, "Pendulum-v1": -150,
             "MountainCarContinuous-v0": 99, "Acrobot-v1": -79, "CartPole-v1": 500,
             "LunarLander-v3": 200}
    lines = ["| env | goal | teacher, steps (train s) | teacher | formula before tuning | formula "
             "| "
             "reference (semantics) | nodes | distill s (CPU s) |", "|---" * 9 + "|"]
    for env_id, d in data.items():
        ref = d.get("reference")
        ref_text = (f"{ref['return']['mean']:.1f} +- {ref['return']['std']:.1f} "
                    f"({ref['semantics']})" if ref else "-")
        lines.append(
            f"| {env_id} | {goals[env_id]} | {d['teacher'].split(' (')[0]} "
            f"{d.get('teacher_steps') or _steps(env_id):.0e} ({d['teacher_seconds']:.0f}) | "
            f"{d['teacher_return']['mean']:.1f} +- {d['teacher_return']['std']:.1f} | "
            f"{d['formula_return_before_tuning']['mean']:.1f} | "
            f"**{d['formula_return']['mean']:.1f}** +- {d['formula_return']['std']:.1f} | "
            f"{ref_text} | {d['nodes']} | {d['seconds']:.0f} "
            f"({'-' if d['cpu_seconds'] is None else format(d['cpu_seconds'], '.0f')}) |")
    (HERE / "table.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    torch.set_num_threads(1)
    if sys.argv[1:] == ["--summary"]:
        summary()
    else:
        for arg in sys.argv[1:]:  # ENV_ID or ENV_ID@key=value,key=value
            env_id, _, variant = arg.partition("@")
            run(env_id, variant)
