"""operon vs gplearn at the paper's SR budget (pop 2000 x 20 generations, tournament 20).

Target: a CartPole-like policy ``0.52 - 2*s2 - 0.595*s3`` plus noise, on states drawn like
CartPole's (200 training rows, 1000 held-out rows). For each engine: median over 3 seeds of the
fit time and held-out R2, the formula of the median-R2 seed, and the evaluations made. Also a
warm-started operon refit (3 generations, seeded with the previous Pareto front) on a fresh
sample, the way S-REINFORCE refits every 10 episodes.

Part (b): real (state, pi_theta(a0|s)) data from a REINFORCE policy on CartPole-v0 (300
episodes at lr 1e-3, seed 0), trained in the benchmark: one trajectory to fit, the next one
held out, as S-REINFORCE sees them.

Run: ``.venv/bin/python benchmarks/bench_sr.py [--data synthetic,real]`` (gplearn ~12 s a fit).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from sreinforce.symbolic import SymbolicRegressor

PAPER = dict(
    population_size=2000, generations=20, tournament_size=20, p_crossover=0.7,
    p_subtree_mutation=0.1, p_hoist_mutation=0.05, p_point_mutation=0.1,
    parsimony_coefficient=0.001, function_set=("add", "sub", "mul", "div", "inv", "cos"),
)


def cartpole_states(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform within CartPole's typical ranges: x, x_dot, theta (rad), theta_dot."""
    return rng.uniform(-1, 1, size=(n, 4)) * [2.4, 1.5, 0.21, 2.0]


def target(X: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    return 0.52 - 2 * X[:, 2] - 0.595 * X[:, 3] + noise * rng.normal(size=len(X))


def real_data() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """States and pi_theta(a0|s) of a trained REINFORCE policy: one episode to fit, one held out."""
    import torch

    from sreinforce.algorithms.reinforce import Reinforce
    from sreinforce.algorithms.rollout import rollout

    agent = Reinforce.from_preset("cartpole", seed=0, lr=1e-3).learn(300, progress=False)
    out = []
    for env_seed in (50_000, 50_001):
        obs = rollout(agent.env, agent.net.numpy_policy(), env_seed,
                      np.random.default_rng(env_seed)).obs
        with torch.no_grad():
            p0 = agent.net.probs(torch.from_numpy(obs))[:, 0].double().numpy()
        out += [obs.astype(np.float64), p0]
    return out[0], out[1], out[2], out[3]


def r2(y: np.ndarray, p: np.ndarray) -> float:
    return float(1 - np.sum((y - p) ** 2) / np.sum((y - y.mean()) ** 2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--noise", type=float, default=0.05)
    parser.add_argument("--backends", default="operon,operon+polish,gplearn",
                        help="operon+polish: operon, then least-squares constants on its front")
    parser.add_argument("--data", default="synthetic,real")
    args = parser.parse_args()
    for data in args.data.split(","):
        rng = np.random.default_rng(12345)
        if data == "synthetic":
            X, Xt = cartpole_states(200, rng), cartpole_states(1000, rng)
            y, yt = target(X, rng, args.noise), target(Xt, rng, 0.0)
        else:
            X, y, Xt, yt = real_data()
        print(f"\n=== {data} data: {len(X)} rows to fit, {len(Xt)} held out ===")
        compare(args, X, y, Xt, yt, rng if data == "synthetic" else None)


def compare(args, X, y, Xt, yt, rng) -> None:
    summary = {}
    for backend in args.backends.split(","):
        runs = []
        for seed in range(args.seeds):
            engine, _, extra = backend.partition("+")
            reg = SymbolicRegressor(backend=engine, random_state=seed, polish=extra == "polish",
                                    **PAPER).fit(X, y)
            runs.append((r2(yt, reg.predict(Xt)), reg.stats_["fit_time_s"], reg))
            print(f"{backend:8s} seed {seed}: {reg.stats_['fit_time_s']:7.2f} s  "
                  f"R2 {runs[-1][0]:.5f}  evals {reg.stats_['evaluations']}  {reg.expression_}",
                  flush=True)
        runs.sort(key=lambda r: r[0])
        med = runs[len(runs) // 2]
        summary[backend] = (statistics.median(r[1] for r in runs), med[0], med[2])

    print("\nbackend   median fit s   median held-out R2   evaluations   formula (median seed)")
    for backend, (t, score, reg) in summary.items():
        print(f"{backend:8s}  {t:12.3f}   {score:18.5f}   {reg.stats_['evaluations']:11d}   "
              f"{reg.expression_}")
    for fast in ("operon", "operon+polish"):
        if {fast, "gplearn"} <= summary.keys():
            ratio = summary["gplearn"][0] / summary[fast][0]
            print(f"speed ratio gplearn/{fast}: {ratio:.1f}x; R2 {fast} "
                  f"{summary[fast][1]:.5f} vs gplearn {summary['gplearn'][1]:.5f} "
                  "(target: >= 30x with R2 >= gplearn's)")
    if "operon" in summary and rng is not None:
        first = summary["operon"][2]
        X2 = cartpole_states(200, rng)
        y2 = target(X2, rng, args.noise)
        warm = SymbolicRegressor(
            backend="operon", random_state=0, **{**PAPER, "generations": 3},
            warm_start_programs=[e.to_json() for e, _ in first.pareto_],
        ).fit(X2, y2)
        print(f"\noperon warm refit (3 generations, {len(first.pareto_)} seeds): "
              f"{warm.stats_['fit_time_s']:.3f} s, held-out R2 {r2(yt, warm.predict(Xt)):.5f}, "
              f"evals {warm.stats_['evaluations']}, {warm.expression_}")

if __name__ == "__main__":
    main()
