"""ReLeaSE and S-ReLeaSE fine-tuning of the pretrained generator (docs/chem.md).

Indices as in ReLeaSE's code and the paper: iterations ``it = 1..n_iterations``; in each,
``n_policy`` policy-gradient steps ``j = 1..n_policy``, each over ``n_policy_replay`` molecules;
then ``n_to_generate`` molecules are sampled for monitoring. S-ReLeaSE fits the 45 SRs at the
end of iteration ``it >= sr_start`` with ``it % sr_every == 0`` on the last policy step's
states and log pi_theta, and samples the first policy step of an iteration ``it >= is_start``
with ``it % sr_every == 0`` from the latest formulas, with the IS loss.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from sreinforce.algorithms.losses import is_loss
from sreinforce.chem.generator import StackGRU
from sreinforce.chem.state import DESIGNS, feature_names
from sreinforce.chem.symbolic_policy import SymbolicTokenPolicy
from sreinforce.chem.vocab import END_ID, N_TOKENS, decode, in_alphabet, pad_ids
from sreinforce.distill import Distiller, Fit, Schedule
from sreinforce.errors import UserError
from sreinforce.runio import CsvLog, write_json
from sreinforce.symbolic.expression import Expression

RewardFn = Callable[[list[str]], np.ndarray]
ITERATION_COLUMNS = ("iteration", "policy_reward", "monitor_reward", "monitor_valid",
                     "monitor_in_range", "monitor_unique", "monitor_logp_mean", "capped",
                     "is_steps", "is_ratio_mean", "is_ratio_max", "is_ess", "is_clip_frac",
                     "is_valid", "seconds", "sr_wait_seconds", "kl_prior")


@dataclass
class ReleaseConfig:
    """Hyperparameters; names follow ReLeaSE's code (n_policy ...) and the paper (SR settings)."""

    algo: str = "release"
    """'release' (policy gradient) or 's-release' (plus 45 SRs, IS steps from the formulas)."""
    predictor: str = "crippen"
    """Shipped predictor giving the reward: 'crippen' or 'experimental' labels."""
    n_iterations: int = 50
    """Outer iterations (ReLeaSE n_iterations)."""
    n_policy: int = 15
    """Policy-gradient steps per iteration (ReLeaSE n_policy); 50 x 15 = 750 episodes."""
    n_policy_replay: int = 10
    """Molecules per policy-gradient step (ReLeaSE n_policy_replay / n_batch)."""
    n_to_generate: int = 1000
    """Molecules sampled after each iteration for monitoring."""
    eval_n: int = 10000
    """Molecules sampled from the pretrained and the fine-tuned generator for the before/after
    metrics (MOSES's 10,000; `metrics.benchmark`)."""
    formula_n: int = 1000
    """S-ReLeaSE: molecules sampled from the final formulas alone for their metrics."""
    fcd_n: int = 2000
    """Valid molecules of each evaluation that enter the FCD (ChemNet is slow on a CPU)."""
    gamma: float = 0.97
    """Discount: token t of a molecule with reward R gets weight R * gamma^t (ReLeaSE's code)."""
    baseline: str = "none"
    """'none' (ReLeaSE's code) or 'mean': R - mean R of the step's batch (variance reduction)."""
    kl_coef: float = 0.0
    """Weight of a penalty beta * (1/B) sum_b sum_t KL(pi_theta(.|prefix) || pi_prior(.|prefix))
    over the step's sampled prefixes, pi_prior = the pretrained generator, frozen (not in
    ReLeaSE or the paper; 0 = off). It keeps the fine-tuned generator's size and diversity
    near the prior's while the reward moves it."""
    repeat_limit: int = 0
    """Memory of the fine-tuning (not in ReLeaSE or the paper; 0 = off): a molecule (canonical
    SMILES) earns reward_in for its first ``repeat_limit`` in-range samples in policy steps;
    later samples of it earn reward_out, so the update stops piling probability onto a few
    molecules (Blaschke et al. 2020's memory-assisted RL, with buckets of identical molecules).
    Monitoring and the final evaluation use the plain reward."""
    scaffold_bucket: int = 0
    """REINVENT-style diversity filter (not in ReLeaSE or the paper; 0 = off): an in-range
    molecule earns reward_in only while its Bemis-Murcko scaffold's bucket holds fewer than
    ``scaffold_bucket`` paid samples, reward_out after (Blaschke et al. 2020; REINVENT 4's
    IdenticalMurckoScaffold filter). Monitoring and the final evaluation use the plain reward."""
    anneal_lr: bool = False
    """Decay the learning rate linearly from lr to 0 over the n_iterations x n_policy steps,
    lr_k = lr (1 - (k-1)/K) at step k (not in ReLeaSE or the paper; as the control tasks'
    ``anneal_lr``)."""
    lr: float = 3e-5
    """Adam learning rate of the fine-tuning (ReLeaSE: Adadelta 0.001)."""
    grad_clip: float = 3.0
    """Gradient-norm clip of each step (ReLeaSE's grad_clipping option)."""
    reward_in: float = 11.0
    """Reward when the predicted logP is in (logp_low, logp_high)."""
    reward_out: float = 1.0
    """Reward of a valid molecule outside the range."""
    reward_invalid: float = 0.0
    """Reward of an invalid SMILES."""
    logp_low: float = 1.0
    logp_high: float = 4.0
    max_tries: int = 20
    """Resampling cap: a replay slot whose molecule still has reward 0 after this many
    samples is kept with reward 0 and counted in ``capped`` (ReLeaSE loops forever)."""
    sr_population: int = 500
    sr_generations: int = 50
    """GP generations per fit (not in the paper; chosen from a measured fit, docs/chem.md)."""
    sr_tournament: int = 20
    sr_p_crossover: float = 0.7
    sr_p_subtree: float = 0.1
    sr_p_hoist: float = 0.05
    sr_p_point: float = 0.1
    sr_parsimony: float = 0.005
    sr_functions: tuple = ("add", "sub", "mul", "div", "cos")
    sr_max_length: int = 30
    sr_start: int = 5
    """First iteration whose end fits the SRs."""
    sr_every: int = 5
    """Fit and IS period in iterations."""
    is_start: int = 11
    """IS on the first policy step of iterations >= is_start with it % sr_every == 0 (15, 20..)."""
    is_clip: float = 10.0
    """Clip of the per-token IS ratios pi_theta / pi_sym (0 = none)."""
    sr_sync: bool = False
    """Fit in line instead of in the background worker."""
    state: str = "grammar"
    """State of a partial SMILES the formulas see (`state.DESIGNS`): 'grammar' (ring labels
    open, branch depth, valence left, last token..., docs/chem.md), 'fingerprint' (Morgan bits
    of the longest parsable prefix) or 'grammar+fingerprint'."""
    sr_bounds: bool = True
    """Clip each formula to the range of the log pi_theta it was fitted on
    (`SymbolicTokenPolicy`); not in the paper."""
    sr_molecules: int = 10
    """Molecules of each fit: those of the iteration's last ``ceil(sr_molecules /
    n_policy_replay)`` policy steps, the newest first (10 = the last step only)."""
    seed: int = 0
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the config."""

    def validate(self) -> ReleaseConfig:
        if self.algo not in ("release", "s-release"):
            raise UserError(f"algo must be release or s-release, got '{self.algo}'")
        if self.predictor not in ("crippen", "experimental"):
            raise UserError(f"predictor must be crippen or experimental, got '{self.predictor}'")
        for name in ("repeat_limit", "scaffold_bucket"):
            if getattr(self, name) < 0:
                raise UserError(f"{name} must be >= 0 (0 = off), got {getattr(self, name)}")
        for name in ("n_iterations", "n_policy", "n_policy_replay", "n_to_generate", "eval_n",
                     "formula_n", "fcd_n",
                     "max_tries", "sr_every", "sr_start", "sr_molecules"):
            if getattr(self, name) < 1:
                raise UserError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.state not in DESIGNS:
            raise UserError(f"state must be one of {', '.join(DESIGNS)}, got '{self.state}'")
        if self.baseline not in ("none", "mean"):
            raise UserError(f"baseline must be none or mean, got '{self.baseline}'")
        if not 0 < self.gamma <= 1:
            raise UserError(f"gamma must be in (0, 1], got {self.gamma}")
        if not (self.kl_coef >= 0 and math.isfinite(self.kl_coef)):
            raise UserError(f"kl_coef must be >= 0, got {self.kl_coef}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise UserError(f"lr must be > 0, got {self.lr}")
        return self

    def sr_params(self) -> dict[str, Any]:
        return dict(backend="operon", population_size=self.sr_population,
                    generations=self.sr_generations, tournament_size=self.sr_tournament,
                    p_crossover=self.sr_p_crossover, p_subtree_mutation=self.sr_p_subtree,
                    p_hoist_mutation=self.sr_p_hoist, p_point_mutation=self.sr_p_point,
                    parsimony_coefficient=self.sr_parsimony,
                    function_set=tuple(self.sr_functions), max_length=self.sr_max_length,
                    variable_names=feature_names(self.state))


def logp_reward(predict: Callable[[list[str]], np.ndarray], config: ReleaseConfig) -> RewardFn:
    """ReLeaSE's reward: reward_in if low < predicted logP < high, else reward_out; invalid: 0."""
    from sreinforce.chem.molecules import is_valid

    def reward(smiles: list[str]) -> np.ndarray:
        r = np.full(len(smiles), config.reward_invalid)
        valid = [i for i, s in enumerate(smiles) if in_alphabet(s) and is_valid(s)]
        if valid:
            logp = predict([smiles[i] for i in valid])
            inside = (logp > config.logp_low) & (logp < config.logp_high)
            r[valid] = np.where(inside, config.reward_in, config.reward_out)
        return r
    return reward


class RepeatLimited:
    """``reward_fn`` with memories: the in-range reward of a molecule is paid while its
    bucket holds fewer samples than the bucket's limit; later samples earn reward_out.

    Buckets, counted in call order over the in-range samples: identical molecules (RDKit
    canonical SMILES, or the string itself when RDKit cannot parse it; limit ``repeat_limit``)
    and, REINVENT's diversity filter, identical Bemis-Murcko scaffolds (limit
    ``scaffold_bucket``; acyclic molecules share the empty scaffold). A limit of 0 is off.
    ``penalised`` counts the samples paid reward_out by either memory."""

    def __init__(self, reward_fn: RewardFn, config: ReleaseConfig) -> None:
        self.reward_fn, self.config = reward_fn, config
        self.counts: dict[str, int] = {}
        self.scaffolds: dict[str, int] = {}
        self.penalised = 0

    def __call__(self, smiles: list[str]) -> np.ndarray:
        from sreinforce.chem.metrics import scaffold
        from sreinforce.chem.molecules import canonical

        c = self.config
        r = np.array(self.reward_fn(smiles), dtype=float)
        for i in np.flatnonzero(r == c.reward_in):
            key = canonical(smiles[i]) or smiles[i]
            paid = True
            if c.repeat_limit:
                self.counts[key] = self.counts.get(key, 0) + 1
                paid = self.counts[key] <= c.repeat_limit
            if c.scaffold_bucket and paid:
                bucket = scaffold(key)
                self.scaffolds[bucket] = self.scaffolds.get(bucket, 0) + 1
                paid = self.scaffolds[bucket] <= c.scaffold_bucket
            if not paid:
                r[i] = c.reward_out
                self.penalised += 1
        return r


def finished_smiles(seq: np.ndarray) -> str:
    """The SMILES of a sampled sequence, or '' when it never reached ``>``."""
    return decode(seq) if END_ID in seq[1:] else ""


def nn_sample(model: StackGRU, n: int, gen: torch.Generator) -> tuple[list[np.ndarray], None]:
    ids, mask = model.sample(n, generator=gen)
    return [row[m] for row, m in zip(ids, mask, strict=True)], None


def replay_batch(sample: Callable[[int], tuple[list[np.ndarray], list | None]],
                 reward_fn: RewardFn, n: int, max_tries: int) -> dict[str, Any]:
    """``n`` molecules, each resampled until its reward is non-zero, at most max_tries times.

    Sampling is batched: rounds of ``n`` samples fill the open slots in order. A slot still
    open after ``max_tries`` rounds keeps its last (zero-reward) sample and is counted capped.
    """
    seqs: list[Any] = [None] * n
    behav: list[Any] = [None] * n
    rewards = np.zeros(n)
    open_slots = list(range(n))
    for _ in range(max_tries):
        cand, cand_logp = sample(n)
        r = reward_fn([finished_smiles(s) for s in cand])
        order = np.argsort(r == 0, kind="stable")  # non-zero first
        still = []
        for slot, k in zip(open_slots, order, strict=False):
            seqs[slot], rewards[slot] = cand[k], r[k]
            behav[slot] = None if cand_logp is None else cand_logp[k]
            if r[k] == 0:
                still.append(slot)
        open_slots = still + open_slots[len(order):]
        if not open_slots:
            break
    return {"seqs": seqs, "behavior_logp": behav, "rewards": rewards,
            "capped": len(open_slots)}


def discounted_weights(rewards: np.ndarray, mask: np.ndarray, gamma: float) -> np.ndarray:
    """R_b * gamma^t for predicted token t of molecule b (ReLeaSE's code), 0 where padded."""
    t = np.arange(mask.shape[1])
    return rewards[:, None] * gamma ** t[None, :] * mask


def prior_kl(full_logp: torch.Tensor, prior: StackGRU, ids: torch.Tensor,
             tmask: torch.Tensor) -> torch.Tensor:
    """sum over the batch's predicted positions of KL(pi_theta || pi_prior), shape ()."""
    with torch.no_grad():
        prior_logp = F.log_softmax(prior(ids), dim=-1)
    kl = (full_logp.exp() * (full_logp - prior_logp)).sum(-1)
    return (kl * tmask).sum()


def policy_step(model: StackGRU, opt: torch.optim.Optimizer, batch: dict[str, Any],
                config: ReleaseConfig, use_is: bool, prior: StackGRU | None = None
                ) -> dict[str, float]:
    """One policy-gradient step: L = -(1/B) sum_b sum_t w_bt log pi_theta (or its IS form),
    plus ``kl_coef`` times the batch's KL to ``prior`` when one is given."""
    ids, mask = pad_ids(batch["seqs"])
    ids_t, mask_t = torch.from_numpy(ids), torch.from_numpy(mask)
    logp, full_logp = model.token_logp(ids_t, mask_t, full=True)
    tmask = mask[:, 1:]
    rewards = batch["rewards"]
    if config.baseline == "mean":
        rewards = rewards - rewards.mean()
    w = torch.from_numpy(discounted_weights(rewards, tmask, config.gamma)).float()
    B = len(batch["seqs"])
    stats: dict[str, float] = {}
    if use_is:
        sel = torch.from_numpy(tmask)
        behavior = torch.from_numpy(np.concatenate(batch["behavior_logp"])).float()
        loss, stats = is_loss(logp[sel], behavior, w[sel], config.is_clip)
        loss = loss / B
    else:
        loss = -(logp * w).sum() / B
    if prior is not None and config.kl_coef > 0:
        kl = prior_kl(full_logp, prior, ids_t, torch.from_numpy(tmask)) / B
        loss = loss + config.kl_coef * kl
        stats["kl_prior"] = float(kl.detach())
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
    opt.step()
    return {"loss": float(loss.detach()), **stats}


def sr_data(model: StackGRU, seqs: list[np.ndarray], rewards: np.ndarray,
            config: ReleaseConfig) -> tuple[np.ndarray, np.ndarray, dict[str, Any]] | None:
    """The fit's data: states X of the valid molecules' prefixes and Y = log pi_theta(k | s),
    k = 0..44, under the current network; None when no molecule is valid."""
    from sreinforce.chem.state import prefix_states

    keep = [s for s, r in zip(seqs, rewards, strict=True) if r != 0]
    if not keep:
        return None
    X = np.concatenate([prefix_states(finished_smiles(s), config.state) for s in keep])
    ids, mask = pad_ids(keep)
    with torch.no_grad():
        logits = F.log_softmax(model(torch.from_numpy(ids)), dim=-1).double().numpy()
    Y = logits[mask[:, 1:]]
    changed = float(np.mean(np.any(X[1:] != X[:-1], axis=1))) if len(X) > 1 else 0.0
    return X, Y, {"rows": len(X), "state_changed_share": changed}


def distiller(config: ReleaseConfig) -> tuple[Distiller, deque]:
    """The shared Distiller on S-ReLeaSE's iteration clock: fits after iterations
    ``it >= sr_start`` with ``it % sr_every == 0``, each installed at ``it + sr_every``; the
    IS window opens at ``is_start``. With ``sr_bounds`` each installed pi_sym is clipped to
    the range of its fit's targets: fits install in the order they were made, so the
    returned queue, where the caller appends each fit's (2, 45) range or None, carries the
    ranges to the policy factory."""
    bounds: deque[np.ndarray | None] = deque()

    def policy(exprs: dict[str, Expression]) -> SymbolicTokenPolicy:
        return SymbolicTokenPolicy(list(exprs.values()), config.state, bounds.popleft())

    def fidelity(fit: Fit) -> dict[str, Any]:
        lp = fit.policy.log_probs(fit.X)
        kl = float(np.mean(np.sum(np.exp(fit.Y) * (fit.Y - lp), axis=1)))
        b = fit.policy.bounds
        return {"r2_median": float(np.median(fit.r2_train)), "kl_nn_to_sym": kl,
                "bounds": None if b is None else b.tolist()}

    return Distiller(Schedule(fit_start=config.sr_start, every=config.sr_every,
                           sample_start=config.is_start),
                  [f"token_{k}" for k in range(N_TOKENS)], lambda warm: config.sr_params(),
                  config.seed, policy, sync=config.sr_sync, metrics=fidelity,
                  clock="iteration", keep_history=True), bounds


def step_lr(config: ReleaseConfig, it: int, j: int) -> float:
    """Learning rate of policy step j of iteration it (both 1-based)."""
    if not config.anneal_lr:
        return config.lr
    k, total = (it - 1) * config.n_policy + j, config.n_iterations * config.n_policy
    return config.lr * (1 - (k - 1) / total)


def generator_lr_opt(model: StackGRU, config: ReleaseConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(model.parameters(), lr=config.lr)


def finetune(model: StackGRU, reward_fn: RewardFn, config: ReleaseConfig,
             monitor: Callable[[StackGRU, int], dict[str, float]] | None = None,
             log: Callable[[str], None] = print, out: Path | None = None) -> dict[str, Any]:
    """The ReLeaSE loop (Algorithm 1's schedule for S-ReLeaSE); returns curves and formulas."""
    config.validate()
    torch.manual_seed(config.seed)
    gen = torch.Generator().manual_seed(config.seed)
    np_rng = np.random.default_rng(config.seed)
    opt = generator_lr_opt(model, config)
    prior = None
    if config.kl_coef > 0:
        prior = copy.deepcopy(model).eval()
        prior.requires_grad_(False)
    s_release = config.algo == "s-release"
    dist, fit_bounds = distiller(config) if s_release else (None, None)
    rows, start = [], time.time()
    policy_reward_fn = (RepeatLimited(reward_fn, config)
                        if config.repeat_limit or config.scaffold_bucket else reward_fn)
    csv = CsvLog(out / "iterations.csv", ITERATION_COLUMNS) if out else None
    try:
        for it in range(1, config.n_iterations + 1):
            t0 = time.time()
            if s_release:
                dist.install_due(it)  # the formulas fitted at it - sr_every
            policy_rewards, capped, is_stats, kls, recent = [], 0, {}, [], []
            for j in range(1, config.n_policy + 1):
                use_is = (s_release and j == 1 and dist.schedule.in_formula_window(it)
                          and dist.policy is not None)
                if use_is:
                    sampler = lambda n, p=dist.policy: p.sample(  # noqa: E731
                        n, model.config.max_length, np_rng)
                else:
                    sampler = lambda n: nn_sample(model, n, gen)  # noqa: E731
                batch = replay_batch(sampler, policy_reward_fn, config.n_policy_replay,
                                     config.max_tries)
                for group in opt.param_groups:
                    group["lr"] = step_lr(config, it, j)
                stats = policy_step(model, opt, batch, config, use_is, prior)
                recent = (recent + [batch])[-math.ceil(config.sr_molecules
                                                        / config.n_policy_replay):]
                policy_rewards.append(float(batch["rewards"].mean()))
                capped += batch["capped"]
                if "kl_prior" in stats:
                    kls.append(stats["kl_prior"])
                if use_is:
                    is_stats = {k: stats[k] for k in stats if k.startswith("is_")}
                    is_stats["is_valid"] = float(np.mean(batch["rewards"] != 0))
                if j == config.n_policy and s_release and dist.schedule.fits_at(it):
                    seqs = [s for b in reversed(recent) for s in b["seqs"]][:config.sr_molecules]
                    rews = np.concatenate([b["rewards"] for b in reversed(recent)])
                    data = sr_data(model, seqs, rews[:len(seqs)], config)
                    if data is not None:
                        X, Y, info = data
                        fit_bounds.append(np.stack([Y.min(axis=0), Y.max(axis=0)])
                                           if config.sr_bounds else None)
                        dist.fit(it, X, Y, info)
            row = {"iteration": it, "policy_reward": float(np.mean(policy_rewards)),
                   "capped": capped, "is_steps": int(bool(is_stats)), **is_stats,
                   "sr_wait_seconds": dist.pop_wait_seconds() if s_release else 0.0,
                   "kl_prior": float(np.mean(kls)) if kls else None}
            if monitor is not None:
                row.update(monitor(model, it))
            row["seconds"] = time.time() - t0
            rows.append(row)
            if csv:
                csv.write(row)
            log(f"iteration {it}: policy reward {row['policy_reward']:.2f}"
                + (f", monitor reward {row['monitor_reward']:.2f}, valid "
                   f"{row['monitor_valid']:.1%}, in range {row['monitor_in_range']:.1%}, "
                   f"unique {row['monitor_unique']:.1%}"
                   if "monitor_reward" in row else "")
                + (f", capped {capped}" if capped else "")
                + (f", IS ratio mean {is_stats['is_ratio_mean']:.3g}" if is_stats else ""))
    finally:
        if dist:
            dist.finish()  # every pending fit, in order: the last one is the final pi_sym
        if csv:
            csv.close()
    policy = dist.policy if dist else None
    return {"rows": rows, "fits": dist.history if dist else [], "policy": policy,
            "formulas": None if policy is None else policy.formulas,
            "seconds": time.time() - start,
            "repeat_penalised": getattr(policy_reward_fn, "penalised", 0)}


def config_dict(config: ReleaseConfig) -> dict[str, Any]:
    d = dataclasses.asdict(config)
    d["sr_functions"] = list(d["sr_functions"])
    return d


def _sample_smiles(model: StackGRU, n: int, gen: torch.Generator) -> list[str]:
    seqs, _ = nn_sample(model, n, gen)
    return [finished_smiles(s) for s in seqs]


def run(config: ReleaseConfig, out: Path, generator: str | None = None,
        compare: str | None = None, log: Callable[[str], None] = print) -> dict[str, Any]:
    """``sreinforce chem train``: fine-tune, evaluate before/after, write the run directory."""
    from sreinforce.chem import weights
    from sreinforce.chem.evaluate import corpus_stats, describe
    from sreinforce.chem.metrics import benchmark
    from sreinforce.chem.report import write_report
    from sreinforce.chem.vocab import load_corpus

    config.validate()
    out = Path(out)
    if (out / "summary.json").exists():
        raise UserError(f"{out} already holds a finished run; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    for name in ("iterations.csv",):
        (out / name).unlink(missing_ok=True)
    model, gen_meta = weights.generator(generator)
    predictor, pred_meta = weights.predictor(config.predictor)
    corpus = tuple(load_corpus())
    corpus_canon, corpus_heavy = corpus_stats(corpus)
    write_json(out / "config.json", {"config": config_dict(config), "generator": generator
                                     or "shipped", "generator_steps": gen_meta.get("steps")})
    reward_fn = logp_reward(predictor.predict, config)
    eval_gen = torch.Generator().manual_seed(config.seed + 1)

    from sreinforce.chem.molecules import is_valid

    reference = tuple(sorted(corpus_canon))

    def metrics(smiles: list[str], full: bool = True) -> tuple[dict[str, float], list[dict]]:
        m, rows = describe(smiles, predictor.predict, corpus_canon, config.logp_low,
                           config.logp_high)
        m["mean_reward"] = float(reward_fn(smiles).mean())
        if full:
            m.update(benchmark(smiles, corpus_canon, reference, config.fcd_n))
        return m, rows

    t0 = time.time()
    before, before_rows = metrics(_sample_smiles(model, config.eval_n, eval_gen))
    log(f"before: valid {before['validity']:.1%}, in range (RDKit) {before['in_range_rdkit']:.1%}")

    def monitor(m: StackGRU, it: int) -> dict[str, float]:
        smiles = _sample_smiles(m, config.n_to_generate, eval_gen)
        r = reward_fn(smiles)
        # RDKit's verdict, not r != reward_invalid (a config may give valid molecules 0 too)
        valid = np.array([bool(s) and in_alphabet(s) and is_valid(s) for s in smiles])
        logp = predictor.predict([s for s, v in zip(smiles, valid, strict=True) if v])
        inside = (logp > config.logp_low) & (logp < config.logp_high)
        distinct = {s for s, v in zip(smiles, valid, strict=True) if v}
        return {"monitor_reward": float(r.mean()), "monitor_valid": float(valid.mean()),
                "monitor_unique": len(distinct) / max(int(valid.sum()), 1),
                "monitor_in_range": float(inside.mean()) if len(logp) else 0.0,
                "monitor_logp_mean": float(logp.mean()) if len(logp) else None}

    result = finetune(model, reward_fn, config, monitor=monitor, log=log, out=out)
    after, after_rows = metrics(_sample_smiles(model, config.eval_n, eval_gen))
    log(f"after: valid {after['validity']:.1%}, in range (RDKit) {after['in_range_rdkit']:.1%}")
    from sreinforce.chem.state import prefix_states

    changed = [np.any(st[1:] != st[:-1], axis=1).mean()
               for st in (prefix_states(r["smiles"], config.state)
                          for r in after_rows if r["valid"])]
    summary: dict[str, Any] = {
        "algo": config.algo, "predictor": config.predictor,
        "predictor_held_r2": pred_meta.get("held_r2"),
        "generator_pretrain_steps": gen_meta.get("steps"),
        "corpus_size": len(corpus), "corpus_heavy_atoms_mean": corpus_heavy,
        "before": before, "after": after,
        "final_reward": float(np.mean([r["policy_reward"] for r in result["rows"][-5:]])),
        "max_policy_reward": float(max(r["policy_reward"] for r in result["rows"])),
        "capped_total": int(sum(r["capped"] for r in result["rows"])),
        "repeat_penalised": int(result["repeat_penalised"]),
        "state_changed_share": float(np.mean(changed)) if changed else None,
        "finetune_seconds": result["seconds"], "total_seconds": time.time() - t0,
        "sample_molecules": [r["smiles"] for r in after_rows if r["valid"]][:20],
    }
    if config.algo == "s-release" and result["policy"] is not None:
        from sreinforce.chem.vocab import TOKENS

        sym = result["policy"]
        write_json(out / "formulas.json", {
            "tokens": list(TOKENS), "state": config.state, "fits": result["fits"],
            "final": [e.to_json() for e in sym.formulas],
            "final_bounds": None if sym.bounds is None else sym.bounds.tolist()})
        seqs, _ = sym.sample(config.formula_n, model.config.max_length,
                             np.random.default_rng(config.seed))
        sym_metrics, sym_rows = metrics([finished_smiles(s) for s in seqs], full=False)
        summary["formula_only"] = sym_metrics
        summary["formula_only_molecules"] = [r["smiles"] for r in sym_rows if r["valid"]][:20]
        summary["formulas_first_three"] = {repr(TOKENS[k]): str(sym.formulas[k])
                                           for k in range(3)}
        summary["fits"] = [{k: v for k, v in f.items() if k not in ("formulas", "bounds")}
                           for f in result["fits"]]
    from sreinforce.chem.generator import save as save_generator

    save_generator(model, out / "generator_finetuned.pt", {"finetuned_from": generator
                                                           or "shipped"})
    _write_samples(out / "samples_before.csv", before_rows)
    _write_samples(out / "samples_after.csv", after_rows)
    write_report(out, summary, result["rows"], before_rows, after_rows, config,
                 compare=Path(compare) if compare else None)
    write_json(out / "summary.json", summary)
    return summary


def _write_samples(path: Path, rows: list[dict]) -> None:
    cols = ("smiles", "valid", "predicted_logp", "crippen_logp", "heavy_atoms")
    log = CsvLog(path, cols)
    for r in rows:
        log.write(r)
    log.close()
