"""S-REINFORCE, Algorithm 1 of the paper, with the schedule of its Table 1.

Names: ``sr_start`` = E_tf, ``sr_every`` = E_delta, ``is_stop`` = E_ts, ``episodes`` = E_max.
Episodes count from 1. At episode E:

1. sample from pi_sym if ``use_is`` and ``is_start <= E <= is_stop`` and ``E % sr_every == 0``
   and a formula exists, else from pi_theta (Table 1's window; Algorithm 1's text says
   E_tf < E < E_ts, see docs/choices.md);
2. G_t = rewards-to-go with discount gamma;
3. loss L_is = -sum (pi_theta / pi_sym) G_t on pi_sym episodes, L_mc otherwise; Adam step;
4. if ``E >= sr_start`` and ``E % sr_every == 0``: fit one SR per output on the states
   s_0..s_{T-1} of trajectory E (or of the last ``sr_window`` trajectories), whichever policy
   sampled it, with targets pi_theta(k|s_t) computed after the update.

The fit of episode E is first needed at the start of episode E + sr_every, so it runs in a
background worker while the NN trains on; the loop then waits for exactly that fit.
"""

from __future__ import annotations

import json
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sreinforce.algorithms.base import Agent
from sreinforce.algorithms.losses import is_loss_grad
from sreinforce.algorithms.rollout import Trajectory
from sreinforce.config import regressor_params
from sreinforce.distill import Fitter, r2_score, sr_seed
from sreinforce.policies.symbolic import SymbolicPolicy, output_names
from sreinforce.runio import CsvLog, read_json, write_json
from sreinforce.symbolic.expression import Expression

SR_FITS_COLUMNS = ("episode", "output", "r2_train", "r2_heldout", "argmax_agree", "complexity",
                   "formula")


def is_episodes(config) -> list[int]:
    """Episodes whose trajectory is sampled from pi_sym (given a formula exists by then)."""
    c = config
    if not c.use_is:
        return []
    first = max(c.is_start, c.sr_start + c.sr_every)
    return [e for e in range(first, min(c.is_stop, c.episodes) + 1) if e % c.sr_every == 0]


def fit_episodes(config) -> list[int]:
    """Episodes after whose update the SRs are fitted."""
    c = config
    return [e for e in range(c.sr_start, c.episodes + 1) if e % c.sr_every == 0]


def _request(stored: dict[str, Any]) -> dict[str, Any]:
    """A fit request back from its checkpoint form (tensors and JSON)."""
    params = json.loads(stored["params"])
    params["function_set"] = tuple(params["function_set"])
    return {"X": stored["X"].numpy(), "y": stored["y"].numpy(), "seed": int(stored["seed"]),
            "params": params, "warm": json.loads(stored["warm"])}


class SReinforce(Agent):
    """REINFORCE plus periodic distillation into formulas and importance-sampled episodes.

    After ``learn``, ``agent.symbolic_policy`` is the latest fitted :class:`SymbolicPolicy`.
    """

    algo = "s-reinforce"

    def __init__(self, env: str = "CartPole-v0", seed: int = 0, **kwargs: Any) -> None:
        super().__init__(env, seed, **kwargs)
        c = self.config
        self.output_names = output_names(
            self.space.discrete,
            self.space.n,
            c.discrete_outputs)
        self.symbolic_policy: SymbolicPolicy | None = None
        self._warm: list[list[dict[str, Any]] | None] = [None] * len(self.output_names)
        self._window: deque[np.ndarray] = deque(maxlen=c.sr_window)
        self._since_fit: list[np.ndarray] = []
        self._fitter = Fitter(sync=c.sr_sync)
        self._fits_log: CsvLog | None = None
        self._last_fit: tuple[int, np.ndarray, np.ndarray] | None = None
        self.sr_seconds = 0.0
        self.sr_fits = 0
        self.n_is_episodes = 0

    # --- Algorithm 1 --------------------------------------------------------------------
    def _sampler(self, episode: int) -> tuple[str, Any]:
        self._fitter.start()
        due = episode - self.config.sr_every
        if self._fitter.has(due):
            self._install(due)
        if self._is_episode(episode):
            return "sym", self.symbolic_policy
        return super()._sampler(episode)

    def _is_episode(self, episode: int) -> bool:
        c = self.config
        return (c.use_is and c.is_start <= episode <= c.is_stop and episode % c.sr_every == 0
                and self.symbolic_policy is not None)

    def _loss(self, traj: Trajectory, logp: torch.Tensor, g: torch.Tensor, sampler: str
              ) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
        if sampler != "sym":
            return super()._loss(traj, logp, g, sampler)
        self.n_is_episodes += 1
        return is_loss_grad(logp, torch.from_numpy(traj.behavior_logp).float(), g,
                            self.config.is_clip)

    def _after_update(self, episode: int, traj: Trajectory) -> None:
        c = self.config
        self._window.append(traj.obs)
        self._since_fit.append(traj.obs)
        if episode < c.sr_start or episode % c.sr_every:
            return
        X = np.concatenate(list(self._window)).astype(np.float64)
        Y = self._targets(X)
        budget_warm = c.sr_budget == "fast"
        requests = [{"X": X, "y": Y[:, k], "seed": sr_seed(c.seed, episode, k),
                     "params": regressor_params(c, warm=budget_warm and self._warm[k] is not None),
                     "warm": self._warm[k] if budget_warm else None}
                    for k in range(len(self.output_names))]
        start = time.perf_counter()
        self._fitter.submit(episode, requests)
        self.sr_wait_seconds += time.perf_counter() - start
        self._last_fit = (episode, X, Y)
        self._since_fit = []

    def _targets(self, X: np.ndarray) -> np.ndarray:
        """pi_theta(k|s) for each fitted output (discrete), or mu_k, sigma_k (continuous)."""
        with torch.no_grad():
            obs = torch.from_numpy(X).float()
            if self.space.discrete:
                return self.net.probs(obs).double().numpy()[:, :len(self.output_names)]
            mean, log_std = self.net(obs)
            out = torch.stack([mean, log_std.exp()], dim=2).reshape(len(X), -1)
            return out.double().numpy()

    def _install(self, episode: int) -> None:
        """Wait for fit ``episode``, make it the symbolic policy and log its fidelity."""
        c = self.config
        start = time.perf_counter()
        results = self._fitter.result(episode)
        self.sr_wait_seconds += time.perf_counter() - start
        exprs = {name: Expression.from_json(r["expression"])
                 for name, r in zip(self.output_names, results, strict=True)}
        for k, r in enumerate(results):
            self._warm[k] = r["warm"]
            self.sr_seconds += r["seconds"]
        self.sr_fits += len(results)
        s = self.space
        self.symbolic_policy = SymbolicPolicy(
            exprs, s.discrete, s.n,
            outputs=c.discrete_outputs, prob_rule=c.prob_rule, prob_eps=c.prob_eps,
            std_floor=c.std_floor, low=s.low, high=s.high)
        self._log_fidelity(episode, exprs)

    def _log_fidelity(self, episode: int, exprs: dict[str, Expression]) -> None:
        """sr_fits.csv: R2 on the fit's data and on the states seen since (held out)."""
        if self._fits_log is None:
            return
        _, X, Y = self._last_fit
        held = np.concatenate(self._since_fit).astype(np.float64) if self._since_fit else None
        held_y = self._targets(held) if held is not None else None
        agree = None
        if self.space.discrete and held is not None:
            agree = float(np.mean(self.symbolic_policy.probs(held).argmax(1)
                                  == self._nn_probs(held).argmax(1)))
        for k, (name, expr) in enumerate(exprs.items()):
            r2_held = None if held is None else r2_score(held_y[:, k], expr.evaluate(held))
            self._fits_log.write({"episode": episode, "output": name,
                                  "r2_train": r2_score(Y[:, k], expr.evaluate(X)),
                                  "r2_heldout": r2_held, "argmax_agree": agree,
                                  "complexity": expr.complexity, "formula": str(expr)})

    def _nn_probs(self, X: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.net.probs(torch.from_numpy(X).float()).double().numpy()

    def _finish_training(self) -> None:
        last = self.episode
        if self._fitter.has(last):
            self._install(last)
        self._fitter.close()

    # --- run directory ------------------------------------------------------------------
    def _open_logs(self, out_dir: Path) -> dict[str, CsvLog]:
        self._fits_log = CsvLog(out_dir / "sr_fits.csv", SR_FITS_COLUMNS)
        return {"sr_fits.csv": self._fits_log}

    def _close_logs(self) -> None:
        self._fits_log = None

    def _extra_state(self) -> dict[str, Any]:
        """SR state as JSON and tensors; a fit in flight is stored as its request."""
        pending = {str(e): [{"X": torch.from_numpy(r["X"]), "y": torch.from_numpy(r["y"]),
                             "seed": r["seed"], "params": json.dumps(r["params"]),
                             "warm": json.dumps(r["warm"])} for r in requests]
                   for e, requests in self._fitter.pending_requests().items()}
        last = {}
        if self._last_fit is not None:
            e, X, Y = self._last_fit
            last = {"episode": e, "X": torch.from_numpy(X), "Y": torch.from_numpy(Y)}
        policy = self.symbolic_policy
        return {"symbolic_policy": json.dumps(policy.to_json()) if policy else "",
                "warm": json.dumps(self._warm),
                "window": [torch.from_numpy(o) for o in self._window],
                "since_fit": [torch.from_numpy(o) for o in self._since_fit],
                "last_fit": last, "pending": pending,
                "sr_seconds": self.sr_seconds, "sr_fits": self.sr_fits,
                "n_is_episodes": self.n_is_episodes}

    def _restore_extra(self, extra: dict[str, Any]) -> None:
        if extra["symbolic_policy"]:
            self.symbolic_policy = SymbolicPolicy.from_json(json.loads(extra["symbolic_policy"]))
        self._warm = json.loads(extra["warm"])
        self._window.clear()
        self._window.extend(t.numpy() for t in extra["window"])
        self._since_fit = [t.numpy() for t in extra["since_fit"]]
        last = extra["last_fit"]
        self._last_fit = (int(last["episode"]), last["X"].numpy(), last["Y"].numpy()) if last \
            else None
        pending = extra["pending"]
        if isinstance(pending, str):  # older checkpoints stored the finished fits' results
            self._fitter.restore_results({int(e): r for e, r in json.loads(pending).items()})
        else:
            self._fitter.restore({int(e): [_request(r) for r in requests]
                                  for e, requests in pending.items()})
        self.sr_seconds = float(extra["sr_seconds"])
        self.sr_fits = int(extra["sr_fits"])
        self.n_is_episodes = int(extra["n_is_episodes"])

    def policy(self, kind: str = "nn") -> Any:
        if kind == "symbolic":
            if self.symbolic_policy is None:
                raise ValueError("no formula yet: train past sr_start first")
            return self.symbolic_policy
        return super().policy(kind)

    def summary(self) -> dict[str, Any]:
        out = super().summary()
        if self.symbolic_policy is not None:
            out["symbolic_eval"] = self.evaluate(greedy=False, policy=self.symbolic_policy)
            out["symbolic_eval_greedy"] = self.evaluate(greedy=True, policy=self.symbolic_policy)
            out["expressions"] = {k: str(e) for k, e in self.symbolic_policy.expressions.items()}
        out.update(sr_seconds=self.sr_seconds, sr_fits=self.sr_fits,
                   is_episodes=self.n_is_episodes)
        return out

    def save(self, out_dir: str | Path, logs: dict[str, CsvLog] | None = None) -> None:
        super().save(out_dir, logs)
        if self.symbolic_policy is not None:
            write_json(Path(out_dir) / "policy.json", self.symbolic_policy.to_json())

    def _load_extra(self, run_dir: Path) -> None:
        path = run_dir / "policy.json"
        if path.exists():
            self.symbolic_policy = SymbolicPolicy.from_json(read_json(path))
