"""Grammar features of a partial SMILES: what decides which next character is legal.

`GrammarTracker` reads a SMILES one character (one ReLeaSE token) at a time and keeps what a
SMILES parser keeps: the open ring-bond labels, the branch stack, the atom the next bond
attaches to and the bond orders each atom already uses. `features()` turns that into the
numbers the 45 formulas of S-ReLeaSE see (`FEATURES`, then a one-hot of the last token). The
valences are the usual organic-subset ones (docs/chem.md, "The state"); they are features, not
a validity check: RDKit stays the judge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sreinforce.chem.vocab import END, NEWLINE, START, TOKENS

#: Typical valence of an element (organic subset; aromatic atoms use their element's).
VALENCE = {"B": 3, "C": 4, "N": 3, "O": 2, "P": 3, "S": 2, "F": 1, "Cl": 1, "Br": 1, "I": 1,
           "Se": 2, "Si": 4}
AROMATIC = frozenset("cnops")
BOND_ORDER = {"-": 1.0, "=": 2.0, "#": 3.0, "/": 1.0, "\\": 1.0}
NUMERIC = ("length", "atoms", "open_rings", "depth", "parses", "valence_left", "aromatic",
           "in_bracket", "ring_size", "ring_aromatic", "branch_atoms", "pending_bond",
           "bondable", "needs_atom", "can_close_branch", "can_close_ring")
"""The numeric features, in order: characters so far; atoms so far; open ring-bond labels;
branch depth; 1 if RDKit parses and sanitises the prefix; valence left on the atom the next
bond attaches to (typical valence minus the bond orders it uses and a pending bond symbol's;
aromatic bonds count 1 and aromatic c and n without explicit H have one valence less; 0
without an atom; negative when over); 1 if that atom is aromatic; 1 inside ``[...]``; atoms
since the latest still-open ring label was opened (0 if none); 1 if that ring was opened on an
aromatic atom; atoms since the innermost open ``(`` (0 at depth 0); order of a bond symbol just
read (0 if none); and four indicators of legal moves: ``bondable`` (an atom or ring label was
just completed: the next character may be a bond, ring label, branch, atom or the end),
``needs_atom`` (after the start, ``(``, ``.`` or a bond symbol), ``can_close_branch``
(bondable inside a branch that holds an atom), ``can_close_ring`` (bondable with an open ring
label opened at least 3 atoms back)."""
_SYMBOL_NAMES = {START: "start", END: "end", NEWLINE: "nl", "#": "hash", "%": "pct",
                 "(": "lpar", ")": "rpar", "+": "plus", "-": "minus", "/": "slash", ".": "dot",
                 "=": "eq", "@": "at", "[": "lbr", "]": "rbr", "\\": "bslash"}


def _token_name(tok: str) -> str:
    if tok in _SYMBOL_NAMES:
        return _SYMBOL_NAMES[tok]
    if tok.islower():
        return f"{tok}_lower"
    return tok


FEATURES: tuple[str, ...] = NUMERIC + tuple(f"last_{_token_name(t)}" for t in TOKENS)
"""Feature names: the numeric ones, then ``last_<token>`` (1 for the last token read; ``<``
before the first character)."""
_LAST0 = len(NUMERIC)
_TOKEN_INDEX = {t: i for i, t in enumerate(TOKENS)}


@dataclass
class _Atom:
    element: str
    aromatic: bool
    used: float = 0.0
    valence: float = 0.0
    index: int = 0
    """Position among the prefix's atoms (RDKit keeps SMILES order)."""


@dataclass
class _Ring:
    atom: _Atom
    order: float
    explicit: bool
    atoms_at_open: int


class GrammarTracker:
    """The grammar state of a SMILES prefix; ``push`` one character at a time."""

    def __init__(self) -> None:
        self.prefix = ""
        self.atoms = 0
        self.current: _Atom | None = None
        self.branches: list[tuple[_Atom | None, int]] = []
        self.rings: dict[str, _Ring] = {}
        self.pending = 0.0
        self.bracket: str | None = None
        self.percent: str | None = None
        self.last = START

    # ------------------------------------------------------------------ reading
    def push(self, ch: str) -> None:
        prev, self.last = self.last, ch
        self.prefix += ch
        if self.bracket is not None:
            if ch == "]":
                self._add_atom(*_bracket_atom(self.bracket))
                self.bracket = None
            else:
                self.bracket += ch
            return
        if self.percent is not None:
            self.percent += ch
            if len(self.percent) == 2:
                self._ring(self.percent)
                self.percent = None
            return
        if ch == "l" and prev == "C" and self.current and self.current.element == "C":
            self._retype("Cl")
        elif ch == "r" and prev == "B" and self.current and self.current.element == "B":
            self._retype("Br")
        elif ch.isupper() and ch in VALENCE:
            self._add_atom(ch, False, VALENCE[ch])
        elif ch in AROMATIC:
            self._add_atom(ch.upper(), True, VALENCE[ch.upper()])
        elif ch in BOND_ORDER:
            self.pending = BOND_ORDER[ch]
        elif ch == "[":
            self.bracket = ""
        elif ch == "(":
            self.branches.append((self.current, self.atoms))
        elif ch == ")":
            if self.branches:
                self.current = self.branches.pop()[0]
            self.pending = 0.0
        elif ch == ".":
            self.current, self.pending = None, 0.0
        elif ch.isdigit():
            self._ring(ch)
        elif ch == "%":
            self.percent = ""

    def _retype(self, element: str) -> None:
        a = self.current
        a.valence += VALENCE[element] - VALENCE[a.element]
        a.element = element

    def _bond(self, a: _Atom, b: _Atom, order: float) -> None:
        a.used += order or 1.0
        b.used += order or 1.0

    def _add_atom(self, element: str, aromatic: bool, valence: float, hydrogens: int = 0
                  ) -> None:
        if aromatic and element in ("C", "N") and not hydrogens:
            valence -= 1  # the pi bond of the aromatic ring
        atom = _Atom(element, aromatic, float(hydrogens), float(valence), self.atoms)
        if self.current is not None:
            self._bond(self.current, atom, self.pending)
        self.current, self.pending = atom, 0.0
        self.atoms += 1

    def _ring(self, label: str) -> None:
        """Open ring label ``label`` on the current atom (reserving one bond on it) or close it."""
        if self.current is None:
            return
        ring = self.rings.pop(label, None)
        if ring is None:
            order = self.pending or 1.0
            self.current.used += order
            self.rings[label] = _Ring(self.current, order, bool(self.pending), self.atoms)
        else:
            if self.pending:
                order = self.pending
            elif ring.explicit:
                order = ring.order
            else:
                order = 1.0
            ring.atom.used += order - ring.order
            self.current.used += order
        self.pending = 0.0

    # ------------------------------------------------------------------ features
    def features(self, parses: bool) -> np.ndarray:
        """The feature vector (`FEATURES`); ``parses``: does RDKit parse the prefix."""
        v = np.zeros(len(FEATURES))
        latest = max(self.rings.values(), key=lambda r: r.atoms_at_open, default=None)
        a = self.current
        free = self.bracket is None and self.percent is None
        bondable = (free and a is not None and not self.pending
                    and (self.last.isalpha() or self.last in "])0123456789"))
        needs_atom = free and (self.last in "(.=#-/\\" or self.last == START)
        branch_atoms = (self.atoms - self.branches[-1][1]) if self.branches else 0
        ring_size = (self.atoms - latest.atoms_at_open + 1) if latest else 0
        v[:_LAST0] = (
            len(self.prefix), self.atoms, len(self.rings), len(self.branches), float(parses),
            (a.valence - a.used - self.pending) if a else 0.0, float(bool(a and a.aromatic)),
            float(self.bracket is not None),
            ring_size, float(latest.atom.aromatic) if latest else 0.0,
            branch_atoms, self.pending, float(bondable), float(needs_atom),
            float(bondable and branch_atoms > 0),
            float(bondable and latest is not None and ring_size >= 3))
        if self.last in _TOKEN_INDEX:
            v[_LAST0 + _TOKEN_INDEX[self.last]] = 1.0
        return v


def _bracket_atom(text: str) -> tuple[str, bool, float, int]:
    """(element, aromatic, valence, explicit H) of the inside of ``[...]``, e.g. ``nH``, ``N+``,
    ``C@@H``, ``O-``; an unknown element gets valence 0."""
    i = 0
    while i < len(text) and text[i].isdigit():  # isotope
        i += 1
    rest = text[i:]
    element = ""
    for two in ("Cl", "Br", "Se", "Si", "se"):
        if rest.startswith(two):
            element = two
            break
    if not element and rest and rest[0].isalpha():
        element = rest[0]
    aromatic = element[:1].islower()
    element = element[:1].upper() + element[1:]
    tail = rest[len(element):]
    hydrogens = 0
    if "H" in tail:
        j = tail.index("H") + 1
        hydrogens = int(tail[j]) if j < len(tail) and tail[j].isdigit() else 1
    charge = tail.count("+") - tail.count("-")
    for sign, ch in ((1, "+"), (-1, "-")):
        k = tail.find(ch)
        if k >= 0 and k + 1 < len(tail) and tail[k + 1].isdigit():
            charge = sign * int(tail[k + 1])
    valence = VALENCE.get(element, 0)
    valence = valence + charge if element in ("N", "O", "S", "P") else valence - abs(charge)
    return element, aromatic, float(valence), hydrogens


_ID = {t: i for i, t in enumerate(TOKENS)}
_DIGITS = [_ID[d] for d in "0123456789"]
_ATOM_START = [_ID[c] for c in "BCFINOPSc" "nops"] + [_ID["["]]
_BONDS = [_ID[c] for c in "-=#/\\"]


def allowed_next(t: GrammarTracker) -> np.ndarray:
    """Which of the 45 tokens may follow the prefix ``t`` has read without breaking the SMILES
    syntax (a grammar mask): the end only with every branch and ring label closed, outside a
    bracket and after an atom; ``)`` only inside a branch that holds an atom; ``(`` and ring
    labels only after an atom or ring label; after ``(`` an atom or a bond symbol; no ring
    label closed on the atom that opened it; inside ``[...]`` no end, branch or ``[``; after
    ``%`` only digits; never ``<`` or newline.
    Syntax only: valence and aromaticity stay RDKit's to judge."""
    if t.percent is not None:
        return _AFTER_PERCENT.copy()
    if t.bracket is not None:
        return _IN_BRACKET.copy()
    last = t.last
    if t.pending or last in "(." or last == START:  # an atom must come next
        if last == "(":
            return _AFTER_OPEN.copy()  # or a bond symbol first: C(=O)
        if t.pending and t.current is not None and last != ".":
            return _ATOM_OR_LABEL.copy()  # a bond symbol may precede a ring label: C=1
        return _ATOM.copy()
    if t.current is not None and (last.isalpha() or last in "])0123456789"):  # bondable
        ok = _BONDABLE.copy()
        for label, ring in t.rings.items():  # no ring bond from an atom to itself
            if len(label) == 1 and ring.atoms_at_open == t.atoms:
                ok[_ID[label]] = False
        if t.branches:
            ok[_CLOSE] = t.atoms > t.branches[-1][1]
        elif not t.rings:
            ok[_END] = True
    else:
        ok = _ATOM.copy()
    # letters that only continue an atom (l of Cl, r of Br)
    ok[_L] = last == "C"
    ok[_R] = last == "B"
    return ok


def _mask(ids) -> np.ndarray:
    ok = np.zeros(len(TOKENS), dtype=bool)
    ok[list(ids)] = True
    return ok


_END, _CLOSE, _L, _R = _ID[END], _ID[")"], _ID["l"], _ID["r"]
_AFTER_PERCENT = _mask(_DIGITS)
_IN_BRACKET = ~_mask([_ID[START], _ID[END], _ID[NEWLINE], _ID["("], _ID[")"], _ID["["]])
_ATOM = _mask(_ATOM_START)
_AFTER_OPEN = _mask(_ATOM_START + _BONDS)
_ATOM_OR_LABEL = _mask(_ATOM_START + _DIGITS + [_ID["%"]])
_BONDABLE = _mask(_ATOM_START + _BONDS + [_ID["."], _ID["("], _ID["%"]] + _DIGITS)


def legal_next(seq: np.ndarray) -> tuple[np.ndarray, int]:
    """The grammar mask at each prediction of a token sequence (``<`` first): row t is
    `allowed_next` after ``seq[1:t+1]``, shape (len(seq) - 1, 45), and the number of rows
    that count: through the first token that breaks the syntax, or through ``>`` (every row
    of a sequence cut at max_length). After a broken token the mask means nothing, so the
    rows stop there (`train.grammar_nll`)."""
    tracker = GrammarTracker()
    rows = []
    for token in (int(k) for k in seq[1:]):
        ok = allowed_next(tracker)
        rows.append(ok)
        if not ok[token] or token == _ID[END]:
            break
        tracker.push(TOKENS[token])
    if not rows:
        return np.ones((0, len(TOKENS)), dtype=bool), 0
    return np.stack(rows), len(rows)
