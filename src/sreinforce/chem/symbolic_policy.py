"""S-ReLeaSE's symbolic policy: 45 formulas of the state, one per token, normalised by softmax.

Each formula f_k approximates log pi_theta(k | s) (the paper prints its formulas as log pi);
pi_sym(k | s) = softmax_k(f(s)). Formula outputs are clipped to [-LOGIT_CLIP, LOGIT_CLIP] and a
non-finite output counts as -LOGIT_CLIP, so the distribution is always proper. With ``bounds``
(the least and greatest log pi_theta(k | s) each formula was fitted on) f_k is clipped to its
range too: a formula then cannot make a token likelier than pi_theta ever made it on the fit's
states when it extrapolates to a state it never saw. The state is one of `state.DESIGNS`, built
as the molecule grows.
"""

from __future__ import annotations

import numpy as np

from sreinforce.chem.state import StateTracker, check_design, feature_names
from sreinforce.chem.vocab import END_ID, N_TOKENS, START_ID, TOKENS
from sreinforce.symbolic.expression import Expression

LOGIT_CLIP = 30.0


class FormulaCache:
    """Formula values by state, for sampling many formula sets that share most formulas
    (`final._combine` scores ~500 sets that differ from the kept one in one formula).

    Each distinct state vector gets a row; each formula a column, evaluated once per row it
    is asked about, in batches of the rows it lacks. A formula's value on a state does not
    depend on which other states share its batch (its operations are elementwise), so
    `SymbolicTokenPolicy.log_probs` and `sample` with a cache return the numbers they return
    without one. The prefixes sampled so far are kept as a trie with each node's state row and
    grammar mask, so a prefix an earlier set already drew is not parsed again. Formulas are
    keyed by object (the cache keeps a reference to each); one cache serves one state design,
    with or without the grammar mask.
    """

    def __init__(self) -> None:
        self._rows: dict[bytes, int] = {}
        self._states: list[np.ndarray] = []
        self._cols: dict[int, int] = {}
        self._formulas: list[Expression] = []
        self._vals = np.empty((0, 0))
        self._done = np.zeros((0, 0), dtype=bool)
        self.design: str | None = None
        self.grammar = False
        self.evaluations = 0
        """(formula, state) values computed so far."""
        # the trie: node 0 is the empty prefix; child[(node, token)] -> node
        self.child: dict[tuple[int, int], int] = {}
        self.node_row: list[int] = []
        self._allowed = np.ones((1024, N_TOKENS), dtype=bool)

    def row(self, v: np.ndarray) -> int:
        """The row of state vector ``v``, a new one if no state before was equal."""
        key = v.tobytes()
        r = self._rows.get(key)
        if r is None:
            r = self._rows[key] = len(self._states)
            self._states.append(v.copy())
        return r

    def rows(self, states: np.ndarray) -> np.ndarray:
        return np.fromiter((self.row(v) for v in states), dtype=np.intp, count=len(states))

    def node(self, tracker: StateTracker, grammar: bool) -> int:
        """A new trie node for the prefix ``tracker`` has read."""
        node = len(self.node_row)
        self.node_row.append(self.row(tracker.vector))
        if grammar:
            from sreinforce.chem.grammar import allowed_next

            if node == len(self._allowed):
                self._allowed = np.concatenate((self._allowed, np.ones_like(self._allowed)))
            self._allowed[node] = allowed_next(tracker.grammar)
        return node

    def allowed(self, nodes: list[int]) -> np.ndarray:
        """The grammar masks of trie ``nodes`` (made with ``grammar``), (len(nodes), 45)."""
        return self._allowed[nodes]

    def values(self, formulas: list[Expression], rows: np.ndarray) -> np.ndarray:
        """(len(rows), len(formulas)): each formula on the states of ``rows`` (float64)."""
        cols = np.empty(len(formulas), dtype=np.intp)
        for j, f in enumerate(formulas):
            c = self._cols.get(id(f))
            if c is None:
                c = self._cols[id(f)] = len(self._formulas)
                self._formulas.append(f)
            cols[j] = c
        n_rows, n_cols = len(self._states), len(self._formulas)
        if n_rows > self._vals.shape[0] or n_cols > self._vals.shape[1]:
            shape = tuple(have if need <= have else max(need, 2 * have)
                          for need, have in zip((n_rows, n_cols), self._vals.shape, strict=True))
            vals, done = np.empty(shape), np.zeros(shape, dtype=bool)
            vals[:self._vals.shape[0], :self._vals.shape[1]] = self._vals
            done[:self._done.shape[0], :self._done.shape[1]] = self._done
            self._vals, self._done = vals, done
        block = self._done[np.ix_(rows, cols)]
        if not block.all():
            for j in np.flatnonzero(~block.all(axis=0)):
                todo = np.unique(rows[~block[:, j]])
                c = cols[j]
                states = np.stack([self._states[r] for r in todo])
                self._vals[todo, c] = self._formulas[c].evaluate_rows(states)
                self._done[todo, c] = True
                self.evaluations += len(todo)
        return self._vals[np.ix_(rows, cols)]


class _Walk:
    """The states of ``n`` growing molecules: one `StateTracker` each."""

    def __init__(self, design: str, n: int) -> None:
        self.trackers = [StateTracker(design) for _ in range(n)]

    def states(self, alive: list[int]) -> tuple[np.ndarray, None]:
        return np.stack([self.trackers[i].vector for i in alive]), None

    def allowed(self, alive: list[int]) -> np.ndarray:
        from sreinforce.chem.grammar import allowed_next

        return np.stack([allowed_next(self.trackers[i].grammar) for i in alive])

    def push(self, i: int, token: int) -> None:
        self.trackers[i].push(TOKENS[token])


class _CachedWalk:
    """`_Walk` over a `FormulaCache`'s trie: a molecule's tracker reads its pending tokens
    only when its prefix is new to the trie."""

    def __init__(self, cache: FormulaCache, design: str, n: int, grammar: bool) -> None:
        if cache.design is None:
            cache.design, cache.grammar = design, grammar
            cache.node(StateTracker(design), grammar)
        elif (cache.design, cache.grammar) != (design, grammar):
            raise ValueError(f"this FormulaCache holds '{cache.design}' states "
                             f"{'with' if cache.grammar else 'without'} the grammar mask, not "
                             f"'{design}' {'with' if grammar else 'without'} it")
        self.cache, self.design, self.grammar = cache, design, grammar
        self.node = [0] * n
        self.trackers: list[StateTracker | None] = [None] * n
        self.pending: list[list[int]] = [[] for _ in range(n)]

    def states(self, alive: list[int]) -> tuple[None, np.ndarray]:
        return None, np.array([self.cache.node_row[self.node[i]] for i in alive], dtype=np.intp)

    def allowed(self, alive: list[int]) -> np.ndarray:
        return self.cache.allowed([self.node[i] for i in alive])

    def push(self, i: int, token: int) -> None:
        self.pending[i].append(token)
        key = (self.node[i], token)
        nxt = self.cache.child.get(key)
        if nxt is None:
            t = self.trackers[i]
            if t is None:
                t = self.trackers[i] = StateTracker(self.design)
            for tok in self.pending[i]:
                t.push(TOKENS[tok])
            self.pending[i] = []
            nxt = self.cache.child[key] = self.cache.node(t, self.grammar)
        self.node[i] = nxt


def log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=-1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=-1, keepdims=True))


class SymbolicTokenPolicy:
    """pi_sym over the 45 tokens from 45 `Expression`s of the state (design ``design``)."""

    def __init__(self, formulas: list[Expression], design: str = "fingerprint",
                 bounds: np.ndarray | None = None, grammar: bool = False) -> None:
        if len(formulas) != N_TOKENS:
            raise ValueError(f"need {N_TOKENS} formulas, got {len(formulas)}")
        self.design = check_design(design)
        n = len(feature_names(design))
        if any(f.n_features != n for f in formulas):
            raise ValueError(f"formulas must take the {n} features of the '{design}' state")
        self.formulas = formulas
        self.grammar = grammar
        """With ``grammar`` `sample` draws from pi_sym renormalised over the tokens
        `grammar.allowed_next` permits (the masked policy of `--grammar-mask`), and returns
        those masked log-probabilities."""
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=np.float64)
        if self.bounds is not None and self.bounds.shape != (2, N_TOKENS):
            raise ValueError(f"bounds must have shape (2, {N_TOKENS})")

    def log_probs(self, states: np.ndarray, legal: np.ndarray | None = None,
                  cache: FormulaCache | None = None, rows: np.ndarray | None = None
                  ) -> np.ndarray:
        """(n, 45) log pi_sym(k | s) for states (n, n_features); with ``legal`` (n, 45) the
        distribution renormalised over each row's legal tokens (-inf elsewhere); with
        ``cache`` the formulas' values come from it (the same numbers), for the states given
        or for the cache's state ``rows``."""
        if cache is None:
            states = np.asarray(states, dtype=np.float64)
            if states.ndim != 2 or states.shape[1] != self.formulas[0].n_features:
                raise ValueError(f"states must have shape (n, {self.formulas[0].n_features}), "
                                 f"got {states.shape}")
            v = np.stack([f.evaluate_rows(states) for f in self.formulas], axis=1)
        else:
            v = cache.values(self.formulas, cache.rows(states) if rows is None else rows)
        z = np.clip(np.where(np.isfinite(v), v, -LOGIT_CLIP), -LOGIT_CLIP, LOGIT_CLIP)
        if self.bounds is not None:
            z = np.clip(z, self.bounds[0], self.bounds[1])
        if legal is not None:
            z = np.where(legal, z, -np.inf)
        return log_softmax(z)

    def sample(self, n: int, max_length: int, rng: np.random.Generator,
               cache: FormulaCache | None = None, per_molecule: bool = False
               ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``n`` token sequences (``<`` .. ``>`` or cut at max_length) and per-token log pi_sym
        (``cache``: the same draws, faster when many sets are sampled; see `FormulaCache`).

        Token t of molecule i is drawn by inverting the CDF at a uniform. By default the
        uniforms of a step are the next ones of ``rng``, handed to the molecules still growing
        in order, so where one molecule ends sooner every later molecule's uniforms shift.
        With ``per_molecule`` the uniforms are drawn up front, one row per molecule
        (``rng.random((n, max_length + 1))``): molecule i always draws token t at the same
        uniform, whatever the others do. Two formula sets that differ a little then write
        mostly the same molecules (common random numbers for `final._combine`, whose trials
        then revisit the states a `FormulaCache` holds)."""
        uniforms = rng.random((n, max_length + 1)) if per_molecule else None
        seqs = [[START_ID] for _ in range(n)]
        logps: list[list[float]] = [[] for _ in range(n)]
        walk = (_Walk(self.design, n) if cache is None
                else _CachedWalk(cache, self.design, n, self.grammar))
        alive = list(range(n))
        for t in range(max_length + 1):
            if not alive:
                break
            states, rows = walk.states(alive)
            lp = self.log_probs(states, cache=cache, rows=rows)
            if self.grammar:
                lp = log_softmax(np.where(walk.allowed(alive), lp, -np.inf))
            p = np.exp(lp)
            u = rng.random(len(alive)) if uniforms is None else uniforms[alive, t]
            tokens = np.minimum((p.cumsum(axis=1) < u[:, None]).sum(axis=1), N_TOKENS - 1)
            still = []
            for row, i in enumerate(alive):
                tok = int(tokens[row])
                seqs[i].append(tok)
                logps[i].append(float(lp[row, tok]))
                if tok == END_ID:
                    continue
                still.append(i)
                walk.push(i, tok)
            alive = still
        return [np.array(s) for s in seqs], [np.array(x) for x in logps]
