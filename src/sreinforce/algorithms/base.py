"""The training loop shared by REINFORCE and S-REINFORCE, and the SB3-shaped agent API.

One loop, three hooks: ``_sampler(E)`` picks the policy that samples episode E, ``_loss(traj,
logp, G)`` gives the loss and its gradient d loss / d logp (the network back-propagates it),
``_after_update(E, traj)`` runs after the optimizer step.
REINFORCE uses the defaults; S-REINFORCE (s_reinforce.py) overrides them with Algorithm 1.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sreinforce import __version__
from sreinforce.algorithms.losses import mc_loss_grad, normalize, returns_to_go
from sreinforce.algorithms.optim import FlatAdam
from sreinforce.algorithms.rollout import Trajectory, episode_rng, episode_seed, evaluate, rollout
from sreinforce.config import Config, from_preset
from sreinforce.envs import make_env, space_info
from sreinforce.errors import Interrupted, UserError
from sreinforce.policies.nn import PolicyNet, ValueNet
from sreinforce.runio import (
    FORMAT_VERSION,
    METRICS_COLUMNS,
    TIMING_COLUMNS,
    CsvLog,
    read_json,
    write_json,
)

FINAL_WINDOW = 50  # final_return = mean of the last 50 training returns
CHECKPOINT = "checkpoint.pt"


class Agent:
    """Base agent. ``learn`` may be called repeatedly: the episode counter continues (like
    SB3's ``reset_num_timesteps=False``), so the second call trains episodes E+1..E+N."""

    algo = "reinforce"

    def __init__(self, env: str = "CartPole-v0", seed: int = 0, *, config: Config | None = None,
                 **kwargs: Any) -> None:
        if config is None:
            config = Config(env=env, seed=seed, algo=self.algo, **kwargs)
        self.config = config.replace(algo=self.algo).validate()
        torch.set_num_threads(self.config.torch_threads)
        self.env = self._make_env()
        self.space = space_info(self.env)
        torch.manual_seed(self.config.seed)
        n_out = self.space.n
        self.net = PolicyNet(self.space.obs_dim, tuple(self.config.hidden),
                             self.config.activation, self.space.discrete, n_out,
                             self.config.gaussian_head)
        self.optimizer = FlatAdam(self.net.parameters(), lr=self.config.lr)
        self.value_net: ValueNet | None = None  # REINFORCE with baseline (baseline='value')
        if self.config.baseline == "value":  # made after the policy: its init is unchanged
            self.value_net = ValueNet(self.space.obs_dim, tuple(self.config.hidden),
                                      self.config.activation)
            self.value_optimizer = torch.optim.Adam(self.value_net.parameters(),
                                                    lr=self.config.value_lr)
        self.episode = 0
        self.returns: list[float] = []
        self.wall_seconds = 0.0
        self.sr_wait_seconds = 0.0  # time this episode spent waiting on SR (S-REINFORCE)
        self._run_dir: Path | None = None  # the run directory this agent trains into

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_preset(cls, name: str, **overrides: Any) -> Agent:
        return cls(config=from_preset(name, algo=cls.algo, **overrides))

    def _make_env(self, render_mode: str | None = None):
        c = self.config
        kwargs = dict(c.env_kwargs)
        if c.max_episode_steps:
            kwargs["max_episode_steps"] = c.max_episode_steps
        return make_env(c.env, env_kwargs=kwargs, render_mode=render_mode)

    # --- the three hooks ----------------------------------------------------------------
    def _sampler(self, episode: int) -> tuple[str, Any]:
        return "nn", self.net.numpy_policy()

    def _loss(self, traj: Trajectory, logp: torch.Tensor, g: torch.Tensor, sampler: str
              ) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
        """(loss, d loss / d logp, statistics) for log pi_theta(a_t|s_t) = ``logp``."""
        loss, dlogp = mc_loss_grad(logp, g)
        return loss, dlogp, {}

    def _after_update(self, episode: int, traj: Trajectory) -> None:
        return None

    def _act_dtype(self) -> torch.dtype:
        return torch.int64 if self.space.discrete else torch.float32

    # --- training -------------------------------------------------------------------------
    def train_episode(self, episode: int) -> dict[str, Any]:
        """Algorithm 1's body for episode ``episode``: sample, G_t, loss, step, hooks."""
        c = self.config
        t0 = time.perf_counter()
        sampler, policy = self._sampler(episode)
        traj = rollout(self.env, policy, episode_seed(c.seed, episode),
                       episode_rng(c.seed, episode), where=f"training episode {episode}")
        t1 = time.perf_counter()
        g = returns_to_go(traj.rewards, c.gamma)
        obs = torch.from_numpy(traj.obs)
        if self.value_net is not None:
            g = self._value_update(obs, g, traj)
        if c.normalize_returns:
            g = normalize(g)
        # one batched forward; the gradient flows from d loss / d logp back through the net
        logp, cache = self.net.log_prob_for_update(
            obs, torch.as_tensor(traj.actions, dtype=self._act_dtype()))
        g = torch.from_numpy(g).float()
        if c.ent_coef:  # entropy bonus, score-function form, centred within the episode
            bonus = logp.detach()
            g = g - entropy_coef(c, episode) * (bonus - bonus.mean())
        loss, dlogp, stats = self._loss(traj, logp, g, sampler)
        self.optimizer.zero_grad()
        self.net.accumulate_grad(cache, dlogp)
        if c.anneal_lr:
            for group in self.optimizer.param_groups:
                group["lr"] = learning_rate(c, episode)
        self.optimizer.step()
        t2 = time.perf_counter()
        self._after_update(episode, traj)
        t3 = time.perf_counter()
        sr_wait, self.sr_wait_seconds = self.sr_wait_seconds, 0.0
        row = {"episode": episode, "return": traj.ret, "length": traj.length,
               "loss": float(loss.item()), "sampler": sampler, **stats}
        timing = {"episode": episode, "wall_seconds": t3 - t0,
                  "steps_per_second": traj.length / max(t3 - t0, 1e-9),
                  "rollout_seconds": t1 - t0, "update_seconds": t2 - t1,
                  "sr_wait_seconds": sr_wait}
        return {"row": row, "timing": timing}

    def _value_update(self, obs: torch.Tensor, g: np.ndarray, traj: Trajectory | None = None
                      ) -> np.ndarray:
        """Advantages G_t - V(s_t) with V before this episode, then ``value_steps`` Adam steps
        on the mean squared error of V(s_t) to G_t. An episode cut by the time limit is not
        a terminal state: its G_t gets gamma^(T-t) V(s_T) added (bootstrapping, as SB3 does
        for timeouts) before both uses."""
        with torch.no_grad():
            v = self.value_net(obs).double().numpy()
            if traj is not None and traj.truncated and traj.last_obs is not None:
                v_last = float(self.value_net(torch.from_numpy(traj.last_obs)[None])[0])
                g = g + v_last * self.config.gamma ** np.arange(len(g), 0, -1)
        target = torch.from_numpy(g).float()
        for _ in range(self.config.value_steps):
            loss = torch.nn.functional.mse_loss(self.value_net(obs), target)
            self.value_optimizer.zero_grad()
            loss.backward()
            self.value_optimizer.step()
        return g - v

    def learn(self, episodes: int | None = None, out: str | Path | None = None,
              progress: bool = True, force: bool = False) -> Agent:
        """Train ``episodes`` more episodes (default: the config's); write a run dir to ``out``.

        With ``out``, a checkpoint is written every ``checkpoint_every`` episodes and at the
        end; Ctrl-C stops after the current episode, checkpoints and raises ``Interrupted``.
        """
        n = self.config.episodes if episodes is None else int(episodes)
        if n <= 0:
            raise UserError(f"episodes must be > 0, got {n}")
        out_dir = Path(out) if out is not None else None
        logs: dict[str, CsvLog] = {}
        if out_dir is not None:
            self._prepare_out(out_dir, force)
            logs = {"metrics.csv": CsvLog(out_dir / "metrics.csv", METRICS_COLUMNS),
                    "timing.csv": CsvLog(out_dir / "timing.csv", TIMING_COLUMNS),
                    **self._open_logs(out_dir)}
        tb = _tensorboard(out_dir) if out_dir is not None and self.config.tensorboard else None
        start = time.perf_counter()
        first, last = self.episode + 1, self.episode + n
        window: deque[float] = deque(maxlen=FINAL_WINDOW)
        window.extend(self.returns[-FINAL_WINDOW:])
        every = self.config.checkpoint_every
        try:
            with _Progress(n, enabled=progress) as bar, _StopOnSigint(out_dir) as sigint:
                for episode in range(first, last + 1):
                    try:
                        result = self.train_episode(episode)
                    except UserError as exc:
                        if out_dir is None:
                            raise
                        self.checkpoint(out_dir, logs)
                        raise UserError(f"{exc}; checkpoint of episode {self.episode} saved, "
                                        f"resume with: sreinforce train --resume {out_dir}"
                                        ) from None
                    self.episode = episode
                    self.returns.append(result["row"]["return"])
                    window.append(result["row"]["return"])
                    if logs:
                        logs["metrics.csv"].write(result["row"])
                        logs["timing.csv"].write(result["timing"])
                    if tb is not None:
                        for key, value in result["row"].items():
                            if key not in ("episode", "sampler") and value is not None:
                                tb.add_scalar(f"train/{key}", value, episode)
                    bar.update(episode, sum(window) / len(window),
                               result["timing"]["steps_per_second"])
                    if sigint.stop:
                        self.checkpoint(out_dir, logs)
                        raise Interrupted(f"interrupted after episode {episode}; resume with: "
                                          f"sreinforce train --resume {out_dir}")
                    if out_dir is not None and every and episode % every == 0 and episode < last:
                        self.checkpoint(out_dir, logs)
            self._finish_training()
            self.wall_seconds += time.perf_counter() - start
            if out_dir is not None:
                self.save(out_dir, logs)
        finally:
            for log in logs.values():
                log.close()
            if tb is not None:
                tb.close()
            self._close_logs()
        if out_dir is not None:
            write_json(out_dir / "summary.json", self.summary())
        return self

    def _finish_training(self) -> None:
        return None

    def _open_logs(self, out_dir: Path) -> dict[str, CsvLog]:
        return {}

    def _close_logs(self) -> None:
        return None

    def _prepare_out(self, out_dir: Path, force: bool) -> None:
        """A fresh directory, or this agent's own run continuing; never overwrite another run."""
        config_path = out_dir / "config.json"
        own = self._run_dir is not None and self._run_dir.resolve() == out_dir.resolve()
        if config_path.exists() and not own and not force:
            raise UserError(f"'{out_dir}' already holds a run: pass --force to overwrite it "
                            "or choose another --out")
        out_dir.mkdir(parents=True, exist_ok=True)
        if not own:
            for name in ("metrics.csv", "timing.csv", "summary.json", "sr_fits.csv",
                         CHECKPOINT, "policy.json"):
                (out_dir / name).unlink(missing_ok=True)
        self._run_dir = out_dir
        (out_dir / "summary.json").unlink(missing_ok=True)
        write_json(config_path, self.config_record())

    def config_record(self) -> dict[str, Any]:
        return {"format_version": FORMAT_VERSION, "sreinforce_version": __version__,
                "config": self.config.to_dict(), "space": self.space.to_dict(),
                "torch_version": torch.__version__}

    # --- results ----------------------------------------------------------------------------
    def policy(self, kind: str = "nn") -> Any:
        """The rollout policy ``kind`` ('nn'; S-REINFORCE adds 'symbolic')."""
        if kind != "nn":
            raise UserError(f"this run has no '{kind}' policy (it was trained with {self.algo})")
        return self.net.numpy_policy()

    def evaluate(self, episodes: int | None = None, greedy: bool = False,
                 policy: Any = None, seed: int | None = None) -> dict[str, Any]:
        """Mean/std return over fresh episodes (env seeds 10000+i), sampling or greedy."""
        n = self.config.eval_episodes if episodes is None else episodes
        return evaluate(self.env, policy or self.policy("nn"), n, greedy,
                        seed=self.config.seed if seed is None else seed)

    def summary(self) -> dict[str, Any]:
        c = self.config
        tail = self.returns[-FINAL_WINDOW:]
        return {"format_version": FORMAT_VERSION, "algo": self.algo, "env": c.env,
                "preset": c.preset, "seed": c.seed, "episodes": self.episode,
                "final_return": float(np.mean(tail)) if tail else None,
                "nn_eval": self.evaluate(greedy=False),
                "nn_eval_greedy": self.evaluate(greedy=True),
                "wall_seconds": self.wall_seconds}

    def predict(self, obs: np.ndarray, deterministic: bool = True,
                rng: np.random.Generator | None = None) -> Any:
        """Action for one observation: argmax / mean if deterministic, else a sample."""
        policy = self.net.numpy_policy()
        if deterministic:
            return policy.greedy(np.asarray(obs))
        return policy.sample(np.asarray(obs), rng or np.random.default_rng())[0]

    # --- persistence ----------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """Everything the next episode depends on (episode randomness derives from the seed)."""
        return {"net": _weights(self.net), "optimizer": self.optimizer.state_dict(),
                "episode": self.episode,
                "returns": torch.tensor(self.returns, dtype=torch.float64),
                "wall_seconds": self.wall_seconds, "extra": self._extra_state(),
                **({"value_net": _weights(self.value_net),
                    "value_optimizer": self.value_optimizer.state_dict()}
                   if self.value_net is not None else {})}

    def _restore(self, state: dict[str, Any]) -> None:
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.episode = int(state["episode"])
        self.returns = state["returns"].tolist()
        self.wall_seconds = float(state["wall_seconds"])
        self._restore_extra(state["extra"])
        if self.value_net is not None:
            self.value_net.load_state_dict(state["value_net"])
            self.value_optimizer.load_state_dict(state["value_optimizer"])

    def _extra_state(self) -> dict[str, Any]:
        return {}

    def _restore_extra(self, extra: dict[str, Any]) -> None:
        return None

    def checkpoint(self, out_dir: str | Path, logs: dict[str, CsvLog] | None = None) -> None:
        """Write ``checkpoint.pt`` atomically, with the byte size of every log it matches."""
        out_dir = Path(out_dir)
        state = self.state()
        state["csv_bytes"] = {name: log.size() for name, log in (logs or {}).items()}
        tmp = out_dir / f".{CHECKPOINT}.tmp"
        with open(tmp, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, out_dir / CHECKPOINT)

    def save(self, out_dir: str | Path, logs: dict[str, CsvLog] | None = None) -> None:
        """config.json, model.pt (the state_dict) and a final checkpoint."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        write_json(out_dir / "config.json", self.config_record())
        tmp = out_dir / ".model.pt.tmp"
        torch.save(_weights(self.net), tmp)
        tmp.replace(out_dir / "model.pt")
        self.checkpoint(out_dir, logs)

    @classmethod
    def load(cls, run_dir: str | Path) -> Agent:
        """Load a run directory: config, weights, optimizer, episode counter, formulas."""
        run_dir = Path(run_dir)
        config = load_config(run_dir)
        if cls is Agent or cls.algo != config.algo:
            from sreinforce.algorithms import registry
            cls = registry()[config.algo]
        agent = cls(config=config)
        state = read_checkpoint(run_dir)
        if state is not None:
            try:
                agent._restore(state)
            except (KeyError, TypeError, AttributeError, ValueError, RuntimeError) as exc:
                raise UserError(f"'{run_dir / CHECKPOINT}' does not fit this run or this "
                                f"sreinforce ({type(exc).__name__}: "
                                f"{str(exc).strip().splitlines()[0]})") from None
        elif (run_dir / "model.pt").exists():
            agent.net.load_state_dict(torch.load(run_dir / "model.pt", weights_only=True))
        else:
            raise UserError(f"'{run_dir}' has no checkpoint.pt or model.pt to load")
        agent._load_extra(run_dir)
        agent._run_dir = run_dir
        return agent

    @classmethod
    def resume(cls, run_dir: str | Path, episodes: int | None = None) -> Agent:
        """Load the last checkpoint and cut the logs back to it; ``episodes`` may extend the
        run's total. Then ``learn(out=run_dir)`` continues exactly where it stopped."""
        run_dir = Path(run_dir)
        state = read_checkpoint(run_dir)
        if state is None:
            raise UserError(f"'{run_dir}' has no checkpoint to resume from")
        agent = cls.load(run_dir)
        if episodes is not None and episodes != agent.config.episodes:
            if agent.config.anneal_lr or (agent.config.anneal_ent and agent.config.ent_coef):
                what = "learning rate" if agent.config.anneal_lr else "entropy bonus"
                raise UserError(f"this run anneals its {what} over its "
                                f"{agent.config.episodes} episodes, so it cannot be extended: "
                                "resume it without --episodes")
            if episodes < agent.episode:
                raise UserError(f"--episodes {episodes} is below the {agent.episode} episodes "
                                "already trained")
            agent.config = agent.config.replace(episodes=episodes)
        for name, size in state["csv_bytes"].items():
            path = run_dir / name
            if path.exists() and path.stat().st_size >= size:
                with open(path, "r+b") as f:
                    f.truncate(size)
            elif size:
                raise UserError(f"'{path}' is shorter than its checkpoint: the run is corrupt")
        (run_dir / "summary.json").unlink(missing_ok=True)
        return agent

    def remaining(self) -> int:
        return self.config.episodes - self.episode

    def _load_extra(self, run_dir: Path) -> None:
        return None


def _weights(net: torch.nn.Module) -> dict[str, torch.Tensor]:
    """The state_dict as standalone tensors (the parameters are views of FlatAdam's buffer)."""
    return {k: v.clone() for k, v in net.state_dict().items()}


def learning_rate(config: Config, episode: int) -> float:
    """The Adam learning rate used by the update of episode ``episode`` (1-based)."""
    if not config.anneal_lr:
        return config.lr
    return config.lr * max(0.0, 1.0 - (episode - 1) / config.episodes)


def entropy_coef(config: Config, episode: int) -> float:
    """The entropy-bonus weight of episode ``episode``: ent_coef, or with ``anneal_ent`` the
    same linear decay to 0 as ``anneal_lr``."""
    if not config.anneal_ent:
        return config.ent_coef
    return config.ent_coef * max(0.0, 1.0 - (episode - 1) / config.episodes)


def _tensorboard(out_dir: Path) -> Any:
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise UserError("--tensorboard needs the tensorboard package: "
                        "pip install sreinforce[tensorboard]") from None
    return SummaryWriter(log_dir=str(out_dir / "tensorboard"))


def read_checkpoint(run_dir: Path) -> dict[str, Any] | None:
    path = Path(run_dir) / CHECKPOINT
    if not path.exists():
        return None
    try:
        return torch.load(path, weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file
        raise UserError(f"'{path}' is corrupt ({type(exc).__name__}): delete it to start "
                        "over") from None


class _StopOnSigint:
    """While training into a run directory, Ctrl-C sets ``stop`` instead of raising, so the
    loop can finish the episode and checkpoint a consistent state."""

    def __init__(self, out_dir: Path | None) -> None:
        self.active = out_dir is not None and threading.current_thread() is threading.main_thread()
        self.stop = False

    def __enter__(self) -> _StopOnSigint:
        if self.active:
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.stop = True

    def __exit__(self, *exc: Any) -> None:
        if self.active:
            signal.signal(signal.SIGINT, self._old)


def load_config(run_dir: Path) -> Config:
    path = Path(run_dir) / "config.json"
    if not path.exists():
        raise UserError(f"'{run_dir}' is not a run directory (no config.json)")
    try:
        record = read_json(path)
        version = record["format_version"]
        config = Config.from_dict(record["config"])
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(f"'{path}' is corrupt or incompatible: {exc}") from None
    if version > FORMAT_VERSION:
        raise UserError(f"'{path}' has format_version {version}, newer than this sreinforce "
                        f"({FORMAT_VERSION}): upgrade sreinforce")
    return config


class _Progress:
    """A rich progress bar on a terminal (episode, moving-average return, steps/s)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled and sys.stderr.isatty()
        self._bar = None

    def __enter__(self) -> _Progress:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
            self._bar = Progress(TextColumn("episode {task.completed}/{task.total}"), BarColumn(),
                                 TextColumn("{task.fields[info]}"), TimeRemainingColumn(),
                                 transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task("train", total=self.total, info="")
        return self

    def update(self, episode: int, avg: float, sps: float) -> None:
        if self._bar is not None:
            self._bar.update(self._task, advance=1,
                             info=f"avg50 {avg:8.2f}  {sps:7.0f} steps/s")

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
