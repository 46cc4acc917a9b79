"""The symbolic policy: a few formulas that map the state to action probabilities (discrete) or
to a Gaussian's mean and std (continuous). Needs numpy only: no torch at import or run time.

Rules (stated once here and in docs/choices.md):

- Discrete, ``outputs='remainder'`` (the paper): K-1 formulas give pi(a_0..a_{K-2}); the last
  action gets the remainder 1 - sum. ``outputs='all'``: K formulas, normalised.
  ``outputs='logits'``: K-1 formulas give logit(a_k) - logit(a_{K-1}); pi = softmax(f, 0).
- ``prob_rule='clip'`` (default): each fitted probability is clipped to [eps, 1], the remainder
  is clipped to [eps, 1] too, and the vector is renormalised to sum to 1.
  ``prob_rule='paper'``: a negative fitted probability is replaced by 0.5 ("restricted to 0.5
  when negative", Section 5), then the same clipping and renormalisation make it a distribution.
- Non-finite formula output (any output of a state): that state gets the uniform distribution
  (discrete), or mean = centre of the action bounds and std = 1 (continuous).
- Continuous: one formula for mu and one for sigma per action dimension, in the order
  mu(a0), sigma(a0), mu(a1), sigma(a1), ...; sigma = max(std_floor, formula) (the paper's
  ``max(0.01, .)``). With only the mu formulas (``from_formulas``), sigma = std_floor.
- ``semantics='protected'`` (default): formulas use the protected operators of
  `symbolic.functions`. ``semantics='dsp'`` (DSP's deployment rules, to score published
  formulas as their authors ran them): unprotected ``div``/``log``/..., a NaN output becomes 0,
  then actions are clipped to the bounds. Recorded in policy.json.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sreinforce.errors import UserError
from sreinforce.policies.sampling import sample_categorical, sample_gaussian
from sreinforce.symbolic.expression import Expression
from sreinforce.symbolic.functions import SEMANTICS

POLICY_FORMAT_VERSION = 1


def output_names(discrete: bool, n: int, outputs: str = "remainder") -> list[str]:
    """Names of the fitted outputs: pi(a0).. for discrete, mu(a0), sigma(a0).. for Gaussian."""
    if discrete:
        if outputs == "logits":
            return [f"logit(a{k})" for k in range(n - 1)]
        return [f"pi(a{k})" for k in range(n - 1 if outputs == "remainder" else n)]
    return [name for k in range(n) for name in (f"mu(a{k})", f"sigma(a{k})")]


class SymbolicPolicy:
    """Formulas as a policy with the rollout interface (``sample``, ``greedy``)."""

    def __init__(self, expressions: dict[str, Expression], discrete: bool, n: int,
                 outputs: str = "remainder", prob_rule: str = "clip", prob_eps: float = 1e-3,
                 std_floor: float = 0.01, low: list[float] | None = None,
                 high: list[float] | None = None, semantics: str = "protected") -> None:
        if semantics not in SEMANTICS:
            raise ValueError(f"unknown semantics {semantics!r}; valid: {', '.join(SEMANTICS)}")
        self.semantics = semantics
        self.discrete, self.n, self.outputs = discrete, int(n), outputs
        self.prob_rule, self.prob_eps, self.std_floor = prob_rule, prob_eps, std_floor
        self.low = np.asarray(low if low is not None else [-1.0] * n, dtype=np.float64)
        self.high = np.asarray(high if high is not None else [1.0] * n, dtype=np.float64)
        expected = output_names(discrete, n, outputs)
        mu_only = [x for x in expected if x.startswith("mu")]
        if list(expressions) != expected and (discrete or list(expressions) != mu_only):
            raise ValueError(f"expected formulas for {expected}, got {list(expressions)}")
        self.expressions = dict(expressions)
        self._funcs = [e.evaluate for e in self.expressions.values()]
        self._scalars = [e.scalar() for e in self.expressions.values()]
        self._rng = np.random.default_rng(0)  # predict(deterministic=False) only

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_formulas(cls, formulas: list[str], action_space: Any,
                      variable_names: list[str] | None = None, n_features: int | None = None,
                      **rules: Any) -> SymbolicPolicy:
        """Build from hand-written formulas, e.g. ``["0.52 - 2*s2 - 0.595*s3"]`` for CartPole.

        Discrete with K actions: K-1 formulas (remainder) or K (normalised). Box with m
        dimensions: 2m formulas (mu0, sigma0, mu1, sigma1, ...) or m means (sigma = std_floor).
        """
        import gymnasium as gym

        exprs = [Expression.parse(f, variable_names=variable_names, n_features=n_features)
                 for f in formulas]
        width = max(e.n_features for e in exprs)
        if n_features is None and variable_names is None:
            exprs = [Expression.parse(f, n_features=width) for f in formulas]
        if isinstance(action_space, gym.spaces.Discrete):
            k = int(action_space.n)
            if len(formulas) not in (k - 1, k):
                raise ValueError(f"{k} actions need {k - 1} or {k} formulas, got {len(formulas)}")
            outputs = "remainder" if len(formulas) == k - 1 else "all"
            names = output_names(True, k, outputs)
            return cls(dict(zip(names, exprs, strict=True)), True, k, outputs=outputs, **rules)
        m = int(action_space.shape[0])
        names = output_names(False, m)
        if len(formulas) == m:
            names = [x for x in names if x.startswith("mu")]
        elif len(formulas) != 2 * m:
            raise ValueError(f"{m} action dimensions need {m} or {2 * m} formulas, "
                             f"got {len(formulas)}")
        return cls(dict(zip(names, exprs, strict=True)), False, m,
                   low=action_space.low.tolist(), high=action_space.high.tolist(), **rules)

    # --- the distribution -----------------------------------------------------------------
    def raw(self, obs: np.ndarray) -> np.ndarray:
        """Formula values, shape (n_states, n_formulas)."""
        x = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        out = np.stack([np.broadcast_to(f(x, self.semantics), (x.shape[0],))
                        for f in self._funcs], axis=1)
        return np.where(np.isnan(out), 0.0, out) if self.semantics == "dsp" else out

    def probs(self, obs: np.ndarray) -> np.ndarray:
        """Action probabilities, (K,) for one observation or (n, K) for a batch."""
        if not self.discrete:
            raise TypeError("probs() is for discrete policies; use gaussian()")
        single = np.asarray(obs).ndim == 1
        p = self.normalise(self.raw(obs))
        return p[0] if single else p

    def normalise(self, raw: np.ndarray) -> np.ndarray:
        """The clipping / remainder / renormalisation rules applied to raw formula values."""
        eps = self.prob_eps
        bad = ~np.isfinite(raw).all(axis=1)
        raw = np.where(np.isfinite(raw), raw, 0.0)
        if self.outputs == "logits":
            z = np.concatenate([raw, np.zeros((len(raw), 1))], 1)
            p = np.exp(z - z.max(axis=1, keepdims=True))
            p = p / p.sum(axis=1, keepdims=True)
            p[bad] = 1.0 / self.n
            return p
        if self.prob_rule == "paper":
            raw = np.where(raw < 0, 0.5, raw)
        p = np.clip(raw, eps, 1.0)
        if self.outputs == "remainder":
            p = np.concatenate([p, np.clip(1.0 - p.sum(axis=1, keepdims=True), eps, 1.0)], 1)
        p = p / p.sum(axis=1, keepdims=True)
        p[bad] = 1.0 / self.n
        return p

    def gaussian(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean, std), each (m,) for one observation or (n, m) for a batch."""
        single = np.asarray(obs).ndim == 1
        mean, std = self._gaussian_from_raw(self.raw(obs))
        return (mean[0], std[0]) if single else (mean, std)

    def _gaussian_from_raw(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if raw.shape[1] == self.n:  # means only
            mean, std = raw, np.full_like(raw, self.std_floor)
        else:
            mean, std = raw[:, 0::2], raw[:, 1::2]
        centre = np.broadcast_to((self.low + self.high) / 2, mean.shape)
        mean = np.where(np.isfinite(mean), mean, centre)
        std = np.where(np.isfinite(std), np.maximum(std, self.std_floor), 1.0)
        return mean, std

    def log_prob(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """log pi_sym(a_t|s_t) for a batch of observations and actions, shape (n,)."""
        obs = np.atleast_2d(obs)
        if self.discrete:
            p = self.normalise(self.raw(obs))
            return np.log(p[np.arange(len(p)), np.asarray(actions, dtype=np.int64)])
        mean, std = self.gaussian(obs)
        z = (np.asarray(actions, dtype=np.float64).reshape(mean.shape) - mean) / std
        return (-0.5 * z * z - np.log(std)).sum(1) - 0.5 * math.log(2 * math.pi) * self.n

    def _one(self, obs: np.ndarray) -> np.ndarray:
        """Raw formula values for one observation, via the compiled scalar functions."""
        if self.semantics != "protected":
            return self.raw(obs)
        x = np.asarray(obs, dtype=np.float64).tolist()
        return np.array([[f(x) for f in self._scalars]])

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[Any, float]:
        if self.discrete:
            return sample_categorical(self.normalise(self._one(obs))[0], rng)
        mean, std = self._gaussian_from_raw(self._one(obs))
        return sample_gaussian(mean[0], std[0], rng)

    def act(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> Any:
        """A sampled action (with ``rng``) or the greedy one (without)."""
        return self.greedy(obs) if rng is None else self.sample(obs, rng)[0]

    def greedy(self, obs: np.ndarray) -> Any:
        if self.discrete:
            return int(np.argmax(self.normalise(self._one(obs))[0]))
        return self._gaussian_from_raw(self._one(obs))[0][0]

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[np.ndarray, None]:
        """SB3's ``predict`` on a batch (n, d) or one observation (d,): (actions, None).

        Box actions are clipped to the bounds (as a deployed controller); sampling uses the
        policy's own generator (seeded 0 at construction). ``state``/``episode_start`` are
        accepted for SB3's interface and ignored: a formula has no memory."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        raw = self.raw(obs)
        if self.discrete:
            p = self.normalise(raw)
            if deterministic:
                actions = np.argmax(p, axis=1)
            else:
                c = np.cumsum(p, axis=1)
                u = self._rng.random(len(p))[:, None] * c[:, -1:]
                actions = np.minimum((c <= u).sum(axis=1), self.n - 1)
        else:
            mean, std = self._gaussian_from_raw(raw)
            actions = mean if deterministic else mean + std * self._rng.standard_normal(
                mean.shape)
            actions = np.clip(actions, self.low, self.high)
        return (actions[0] if single else actions), None

    # --- exports ----------------------------------------------------------------------------
    def __str__(self) -> str:
        lines = [f"{name} = {expr}" for name, expr in self.expressions.items()]
        if self.discrete and self.outputs == "logits":
            lines.append(f"pi = softmax({', '.join(self.expressions)}, 0)")
        elif self.discrete and self.outputs == "remainder":
            fitted = " - ".join(self.expressions)
            lines.append(f"pi(a{self.n - 1}) = 1 - {fitted}")
        return "\n".join(lines)

    def latex(self) -> str:
        out = []
        for name, expr in self.expressions.items():
            head = name.replace("pi(", r"\pi(").replace("mu(", r"\mu(").replace("sigma(",
                                                                                 r"\sigma(")
            head = head.replace("(a", "(a_").replace(")", ")")
            out.append(f"{head} = {expr.latex()}")
        return "\n".join(out)

    def to_json(self) -> dict[str, Any]:
        return {"format_version": POLICY_FORMAT_VERSION, "discrete": self.discrete, "n": self.n,
                "outputs": self.outputs, "prob_rule": self.prob_rule, "prob_eps": self.prob_eps,
                "std_floor": self.std_floor, "low": self.low.tolist(), "high": self.high.tolist(),
                "semantics": self.semantics,
                "expressions": {k: e.to_json() for k, e in self.expressions.items()}}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SymbolicPolicy:
        version = data.get("format_version") if isinstance(data, dict) else None
        if not isinstance(version, int):
            raise UserError("not a symbolic policy JSON (no format_version)")
        if version > POLICY_FORMAT_VERSION:
            raise UserError(f"policy format_version {version} is newer than this sreinforce "
                            f"supports ({POLICY_FORMAT_VERSION}): upgrade sreinforce")
        stored = data["expressions"]
        order = [k for k in output_names(data["discrete"], data["n"], data["outputs"])
                 if k in stored]  # JSON writers may sort keys: restore the output order
        exprs = {k: Expression.from_json(stored[k]) for k in order}
        return cls(exprs, data["discrete"], data["n"], outputs=data["outputs"],
                   prob_rule=data["prob_rule"], prob_eps=data["prob_eps"],
                   std_floor=data["std_floor"], low=data["low"], high=data["high"],
                   semantics=_semantics(data))

    def python(self) -> str:
        """Source of a standalone module (numpy only) defining ``probs(obs)`` / ``act(obs)``."""
        if self.semantics != "protected":
            raise UserError("the python export writes protected semantics only; this policy "
                            f"uses '{self.semantics}' (export it as JSON)")
        parts, names = [], []
        for i, expr in enumerate(self.expressions.values()):
            src = expr.python(name=f"_f{i}")
            parts.append(src.replace("import numpy as np\n\n\n", ""))
            names.append(f"_f{i}")
        header = ('"""Symbolic policy exported by sreinforce (numpy only).\n\n'
                  + str(self).replace("\\", "\\\\") + '\n"""\nimport numpy as np\n\n'
                  f"DISCRETE = {self.discrete}\nN = {self.n}\nOUTPUTS = {self.outputs!r}\n"
                  f"PROB_RULE = {self.prob_rule!r}\nPROB_EPS = {self.prob_eps!r}\n"
                  f"STD_FLOOR = {self.std_floor!r}\nLOW = np.array({self.low.tolist()!r})\n"
                  f"HIGH = np.array({self.high.tolist()!r})\n\n")
        body = f"FORMULAS = [{', '.join(names)}]\n" + _MODULE_TAIL
        return header + "\n\n".join(parts) + "\n\n" + body


def _semantics(data: dict[str, Any]) -> str:
    """The ``semantics`` of a policy.json (files before it existed are protected)."""
    value = data.get("semantics", "protected")
    if value not in SEMANTICS:
        raise UserError(f"unknown policy semantics {value!r}; valid: {', '.join(SEMANTICS)}")
    return value


_MODULE_TAIL = '''

def _raw(obs):
    x = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    return np.stack([np.broadcast_to(f(x), (x.shape[0],)) for f in FORMULAS], axis=1)


def probs(obs):
    """Action probabilities (discrete policies), the same rules as SymbolicPolicy."""
    single = np.asarray(obs).ndim == 1
    raw = _raw(obs)
    bad = ~np.isfinite(raw).all(axis=1)
    raw = np.where(np.isfinite(raw), raw, 0.0)
    if OUTPUTS == "logits":
        z = np.concatenate([raw, np.zeros((len(raw), 1))], 1)
        p = np.exp(z - z.max(axis=1, keepdims=True))
        p = p / p.sum(axis=1, keepdims=True)
        p[bad] = 1.0 / N
        return p[0] if single else p
    if PROB_RULE == "paper":
        raw = np.where(raw < 0, 0.5, raw)
    p = np.clip(raw, PROB_EPS, 1.0)
    if OUTPUTS == "remainder":
        p = np.concatenate([p, np.clip(1.0 - p.sum(axis=1, keepdims=True), PROB_EPS, 1.0)], 1)
    p = p / p.sum(axis=1, keepdims=True)
    p[bad] = 1.0 / N
    return p[0] if single else p


def gaussian(obs):
    """(mean, std) of continuous policies."""
    single = np.asarray(obs).ndim == 1
    raw = _raw(obs)
    if raw.shape[1] == N:
        mean, std = raw, np.full_like(raw, STD_FLOOR)
    else:
        mean, std = raw[:, 0::2], raw[:, 1::2]
    mean = np.where(np.isfinite(mean), mean, np.broadcast_to((LOW + HIGH) / 2, mean.shape))
    std = np.where(np.isfinite(std), np.maximum(std, STD_FLOOR), 1.0)
    return (mean[0], std[0]) if single else (mean, std)


def act(obs, rng=None):
    """Greedy action (argmax / mean) without rng; a sample with a numpy Generator."""
    if DISCRETE:
        p = probs(obs)
        if rng is None:
            return int(np.argmax(p))
        c = np.cumsum(p)
        return min(int(np.searchsorted(c, rng.random() * c[-1], side="right")), N - 1)
    mean, std = gaussian(obs)
    return mean if rng is None else mean + std * rng.standard_normal(N)
'''
