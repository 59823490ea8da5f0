"""Grammar-constrained decoding: the seq2seq may only emit primitives that keep the program well typed
and bind every tagged phrase of the query exactly once.

The decoder writes programs in stack (post-fix) order, so a prefix is *viable* when every step finds
its inputs on the type stack (the type checker's rule, :mod:`nsman.dsl.typecheck`, applied one step at a
time). Two more rules come from the two-step parser itself: a primitive with a tag slot
(``filter_color[COL]``) needs a still unbound phrase of that tag in the abstract query, and ``<END>``
is allowed only when the stack holds exactly one value and every tagged phrase has been bound (in the
question engine's data each phrase is the argument of exactly one step: 19,773 of 19,773 mini
questions). A ``Bool`` or an action (nothing consumes them) can only be the last step's output, a
stack never grows beyond ``max_depth`` values (the deepest template program needs 2), and a token is
allowed only when the program can still be completed from it (:func:`completable`, a fixpoint over the
finite graph of (type stack, slot kinds left)), so greedy decoding and sampling never walk into a dead end.

:class:`DecodeConstraint` keeps this state per sequence of a batch; ``mask()`` gives the allowed
output tokens for the next step (should nothing be viable, which the lookahead prevents, only ``<END>``
is: that program is then rejected as ill-typed), and
``advance(ids)`` consumes the chosen ones. The same masks restrict the
teacher-forced training loss (:func:`gold_masks`), so training and decoding share one softmax support.
"""

from __future__ import annotations

import threading
from functools import lru_cache
from typing import NamedTuple

import torch

from nsman.dsl.primitives import PRIMITIVES, Type
from nsman.models.components.tags import CONCEPT_TAGS, Abstracted

END_TOKEN, PAD_TOKEN = "<END>", "<PAD>"
TERMINAL = (Type.BOOL, Type.ACTION)  # nothing consumes these: they can only be the last step's output
TAG_POS = {t: i for i, t in enumerate(CONCEPT_TAGS)}
Sig = tuple[tuple[Type, ...], Type, int]  # inputs, output, index of the slot's tag in CONCEPT_TAGS (-1: none)
# the primitives that can end a program, per terminal output type (an answer-type head's roots)
ROOTS: dict[Type, tuple[str, ...]] = {t: tuple(n for n, p in PRIMITIVES.items() if p.output == t) for t in TERMINAL}


def _signature(p) -> Sig:
    """A primitive's (inputs, output, slot tag index) as the grammar steps it."""
    return (p.inputs, p.output, TAG_POS[p.tag] if p.tag else -1)


_SIGS: tuple[Sig, ...] = tuple(sorted({_signature(p) for p in PRIMITIVES.values()}, key=lambda s: (len(s[0]), str(s))))


class Ends(NamedTuple):
    """What a set of answer classes lets a program end in: its value ``types``, the terminal primitives'
    ``names`` (a ``Bool`` / ``Action`` class allows every primitive of that output, a primitive's name
    itself only) and their signatures with the slot by kind (``kind_sigs``, as :func:`_state_graph` steps)."""
    types: frozenset[Type]
    kind_sigs: frozenset[Sig]
    names: frozenset[str]


@lru_cache(maxsize=1024)
def ends_of(answers: frozenset | None) -> Ends | None:
    """The :class:`Ends` of a set of answer classes (value types and / or terminal primitive names,
    :mod:`nsman.models.components.answer_type`); None: any."""
    if answers is None:
        return None
    types, names = set(), set()
    for a in answers:
        if isinstance(a, str):
            if a not in PRIMITIVES or PRIMITIVES[a].output not in TERMINAL:
                raise ValueError(f"answer class {a!r} is no primitive with a terminal output ({', '.join(map(str, TERMINAL))})")
            names.add(a)
            types.add(PRIMITIVES[a].output)
        else:
            types.add(a)
            names.update(ROOTS.get(a, ()))
    kinds = frozenset(_kind_sig(_signature(PRIMITIVES[n])) for n in names)
    return Ends(frozenset(types), kinds, frozenset(names))


def _apply(stack: tuple[Type, ...], left: tuple[int, ...], sig: Sig) -> tuple[tuple[Type, ...], tuple[int, ...]]:
    """The (type stack, unbound counts per tag or slot kind) after one primitive, unchecked."""
    inputs, output, tag = sig
    rest = stack[: len(stack) - len(inputs)]
    return rest + (output,), (left if tag < 0 else left[:tag] + (left[tag] - 1,) + left[tag + 1:])


def _step(stack: tuple[Type, ...], left: tuple[int, ...], sig: Sig, max_depth: int):
    """The state after one primitive (:func:`_apply`), or None when the grammar forbids it here."""
    inputs, output, tag = sig
    k = len(inputs)
    if len(stack) < k or (k and stack[len(stack) - k:] != inputs):
        return None
    if tag >= 0 and left[tag] <= 0:
        return None
    if len(stack) - k + 1 > max_depth:
        return None
    new_stack, new_left = _apply(stack, left, sig)
    if output in TERMINAL and (len(new_stack) > 1 or any(new_left)):
        return None
    return new_stack, new_left


# Slot tags by what their primitives do to the type stack: filter_* (ObjSet -> ObjSet) for CAT / COL /
# MAT, locate (ObjSet -> Obj), relate and pick_and_place (Obj -> ...), hyper_relate (Obj, Obj -> ObjSet).
_KIND_OF_TAG = {"CAT": 0, "COL": 0, "MAT": 0, "LOC": 1, "REL": 2, "HREL": 3}
_TAG_KIND = tuple(_KIND_OF_TAG[t] for t in CONCEPT_TAGS)


def _kind_sig(sig: Sig) -> Sig:
    """A signature with its slot by kind (:data:`_TAG_KIND`) instead of by tag, as :func:`_state_graph` steps."""
    i, o, t = sig
    return i, o, _TAG_KIND[t] if t >= 0 else -1


def _flags(left: tuple[int, ...]) -> tuple[int, ...]:
    """Per slot kind, 1 when some phrase of that kind is still unbound."""
    out = [0] * 4
    for i, n in enumerate(left):
        if n > 0:
            out[_TAG_KIND[i]] = 1
    return tuple(out)


@lru_cache(maxsize=8)
def _state_graph(max_depth: int) -> tuple[frozenset, dict]:
    """(every abstract state, predecessors per state) of the grammar over (type stack, which slot kinds
    still have unbound phrases), for any answer type. A step is :func:`_step` on the kind flags; a slot
    kind with phrases left may, after one more slot step, have some left (the flag stays) or none
    (``_step``'s decrement)."""
    sigs = sorted({_kind_sig(s) for s in _SIGS}, key=str)
    succ: dict = {}
    todo = [((), tuple(m >> i & 1 for i in range(4))) for m in range(16)]
    while todo:
        st = todo.pop()
        if st in succ:
            continue
        stack, flags = st
        nxt = []
        for sig in sigs:
            after = _step(stack, flags, sig, max_depth)
            if after is None:
                continue
            nxt.append(after)
            if sig[2] >= 0 and sig[1] not in TERMINAL:
                nxt.append((after[0], flags))
        succ[st] = nxt
        todo += [n for n in nxt if n not in succ]
    pred: dict = {}
    for st, nxt in succ.items():
        for n in nxt:
            pred.setdefault(n, []).append(st)
    return frozenset(succ), pred


@lru_cache(maxsize=8)
def _ends_index(max_depth: int) -> tuple[tuple, dict]:
    """(the final states of :func:`_state_graph`: one value, every slot kind bound; per state, the terminal
    step signatures that may follow it), computed once per depth for every answer-type set."""
    states, _ = _state_graph(max_depth)
    sigs = sorted({_kind_sig(s) for s in _SIGS if s[1] in TERMINAL}, key=str)
    finals = tuple(st for st in states if len(st[0]) == 1 and not any(st[1]))
    steps = {}
    for st in states:
        ok = frozenset(sig for sig in sigs if _step(st[0], st[1], sig, max_depth) is not None)
        if ok:
            steps[st] = ok
    return finals, steps


@lru_cache(maxsize=64)
def _completable_states(max_depth: int, ends: Ends | None = None) -> frozenset:
    """Every abstract state from which a one-value, all-bound program (ending as ``ends`` allows, None:
    any way) can be reached: a backward search over :func:`_state_graph` from those final states. One
    graph serves every ``ends``: the final state of a terminal step (``Bool`` / ``Action``) does not say
    which step it was, so with ``ends`` the search starts from the states one allowed terminal step
    before it, and the final states themselves are added after (nothing follows a terminal value)."""
    states, pred = _state_graph(max_depth)
    finals, terminal_steps = _ends_index(max_depth)
    if ends is None:
        good = set(finals)
    else:
        good = {st for st in finals if st[0][0] not in TERMINAL and st[0][0] in ends.types}
        good |= {st for st, ok in terminal_steps.items() if not ok.isdisjoint(ends.kind_sigs)}  # all terminal (ends_of)
    queue = list(good)
    while queue:
        for p in pred.get(queue.pop(), ()):
            if p not in good:
                good.add(p)
                queue.append(p)
    if ends is not None:
        good |= {st for st in finals if st[0][0] in TERMINAL and st[0][0] in ends.types}
    return frozenset(good)


def completable(stack: tuple[Type, ...], left: tuple[int, ...], max_depth: int = 4,
                answers: frozenset | None = None) -> bool:
    """Whether some continuation ends as a one-value program (of a class in ``answers``: value types
    and / or terminal primitive names, None: any) with every tagged phrase bound."""
    return (stack, _flags(left)) in _completable_states(max_depth, ends_of(None if answers is None else frozenset(answers)))


class _States:
    """The grammar states met while decoding with one output vocabulary and depth, shared by every
    :class:`DecodeConstraint` of them (states recur across sequences and batches): each (type stack,
    unbound counts, answer ends) once, by number, with its allowed-token row (and its negation) once
    built, and the state each (state, token) step leads to. A number is all a sequence carries from step
    to step, so a step costs a lookup, not a state's hash (its type stack hashes Python-level enums).

    A row is built once per :func:`row_key`: what is allowed next depends on an unbound count only up to
    2 (is a phrase of the tag left; is one left after binding one more), so states that differ only in
    counts above 2 share their row."""

    def __init__(self, tokens: tuple[str, ...]):
        self.names = [t.split("[", 1)[0] for t in tokens]
        self.sig: list[Sig | None] = [None if n not in PRIMITIVES else _signature(PRIMITIVES[n]) for n in self.names]
        self.keys: list[tuple] = []  # state number -> (type stack, unbound counts, Ends or None)
        self.number: dict[tuple, int] = {}
        # by state number: its ([1, V] bool allowed-token row, the row's negation); None: not looked up yet
        self.row: list[tuple[torch.Tensor, torch.Tensor] | None] = []
        self.rows: dict[tuple, tuple[torch.Tensor, torch.Tensor]] = {}  # row_key -> (allowed, forbidden)
        self.after: dict[tuple[int, int], int] = {}  # (state, token id of a primitive) -> state
        self._lock = threading.Lock()

    def of(self, key: tuple) -> int:
        """The number of a state, a new one for a state not met before (under a lock: the app decodes on
        several threads; a number is published once its state is stored)."""
        n = self.number.get(key)
        if n is None:
            with self._lock:
                n = self.number.get(key)
                if n is None:
                    n = len(self.keys)
                    self.keys.append(key)
                    self.row.append(None)
                    self.number[key] = n
        return n


def row_key(key: tuple) -> tuple:
    """A grammar state (type stack, unbound counts, ends) as far as its allowed-token row depends on it:
    each count capped at 2 (:class:`_States`)."""
    stack, left, ends = key
    return stack, tuple(c if c < 2 else 2 for c in left), ends


@lru_cache(maxsize=8)
def _states(tokens: tuple[str, ...], max_depth: int) -> _States:
    return _States(tokens)


class DecodeConstraint:
    """Per sequence of a batch: the grammar state of its decoded prefix. ``answers`` (one entry per
    query, a set of answer classes or None for any) restricts how the program may end, e.g. to what an
    answer-type head predicts for the query: a :class:`Type` allows any program of that value type, a
    terminal primitive's name (``greater``, ``grasp``) that last step (with that output type); a set no
    program of that query could end in (given its tagged phrases and ``max_depth``) restricts nothing."""

    def __init__(self, out_tokens: list[str], queries: list[Abstracted], max_depth: int = 4,
                 answers: list[frozenset | None] | None = None):
        self.tokens = list(out_tokens)
        self.max_depth = max_depth
        self.end = self.tokens.index(END_TOKEN)
        self._states = _states(tuple(self.tokens), max_depth)
        # per output token: its primitive's name and signature (None for the specials)
        self.names, self.sig = self._states.names, self._states.sig
        left = [tuple(sum(t == c for t in q.tokens) for c in CONCEPT_TAGS) for q in queries]
        if answers is not None and len(answers) != len(queries):
            raise ValueError(f"answers: {len(answers)} entries for {len(queries)} queries")
        ends = [None if a is None else ends_of(frozenset(a)) for a in (answers if answers is not None else [None] * len(queries))]
        ends = [  # a set this query cannot end in restricts nothing
            None if e is None or ((), _flags(lf)) not in _completable_states(max_depth, e) else e
            for e, lf in zip(ends, left)
        ]
        # per sequence: the number of its grammar state (:class:`_States`), and whether it has ended
        self._state = [self._states.of(((), lf, e)) for lf, e in zip(left, ends)]
        self.done = [False] * len(queries)
        self._ended: tuple[torch.Tensor, torch.Tensor] | None = None  # an ended sequence's rows: all allowed, its negation

    @property
    def stacks(self) -> list[tuple[Type, ...]]:
        """Per sequence, the type stack of its decoded prefix."""
        return [self._states.keys[s][0] for s in self._state]

    @property
    def left(self) -> list[tuple[int, ...]]:
        """Per sequence, how many phrases of each tag (``CONCEPT_TAGS`` order) are still unbound."""
        return [self._states.keys[s][1] for s in self._state]

    @property
    def answers(self) -> list[Ends | None]:
        """Per sequence, how its program may end (None: any way)."""
        return [self._states.keys[s][2] for s in self._state]

    def allowed(self, b: int) -> list[bool]:
        """The output tokens sequence ``b`` may emit next (everything once it has ended)."""
        return self._row(b)[0].tolist()

    def _row(self, b: int, negated: bool = False) -> torch.Tensor:
        """[1, V] bool: :meth:`allowed` as a tensor (``negated``: its negation), cached per grammar state."""
        if self.done[b]:
            if self._ended is None:
                row = torch.ones((1, len(self.tokens)), dtype=torch.bool)
                self._ended = (row, ~row)
            return self._ended[negated]
        s = self._state[b]
        rows = self._states.row[s]
        return (rows if rows is not None else self._build(s))[negated]

    def _build(self, s: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The (allowed-token row, its negation) of grammar state ``s`` (stored in the shared :class:`_States`,
        built once per :func:`row_key`)."""
        key = self._states.keys[s]
        rk = row_key(key)
        rows = self._states.rows.get(rk)
        if rows is None:
            row = self._compute_row(*key)
            rows = self._states.rows[rk] = (row, ~row)
        self._states.row[s] = rows
        return rows

    def _compute_row(self, stack: tuple[Type, ...], left: tuple[int, ...], ends: Ends | None) -> torch.Tensor:
        """[1, V] bool: the tokens the grammar allows after a prefix in this state."""
        good = _completable_states(self.max_depth, ends)
        out = [False] * len(self.tokens)
        for i, sig in enumerate(self.sig):
            if sig is None:
                continue
            if ends is not None and sig[1] in TERMINAL and self.names[i] not in ends.names:
                continue  # a terminal step the answer classes do not allow (less where only greater is)
            nxt = _step(stack, left, sig, self.max_depth)
            out[i] = nxt is not None and (nxt[0], _flags(nxt[1])) in good
        done = len(stack) == 1 and not any(left) and (ends is None or stack[0] in ends.types)
        out[self.end] = done or not any(out)
        return torch.tensor([out], dtype=torch.bool)

    def mask(self, device=None) -> torch.Tensor:
        """[B, V] bool: True where the token is allowed next."""
        return self._rows(False, device)

    def forbidden(self, device=None) -> torch.Tensor:
        """[B, V] bool: ``~mask()``, True where the token is not allowed next (each state's row built once)."""
        return self._rows(True, device)

    def _rows(self, negated: bool, device) -> torch.Tensor:
        if not self._state:
            return torch.zeros((0, len(self.tokens)), dtype=torch.bool, device=device)
        return torch.cat([self._row(b, negated) for b in range(len(self._state))]).to(device)

    def reorder(self, rows) -> None:
        """Row ``i`` takes the state of row ``rows[i]`` (beam search keeps the best continuations)."""
        self._state = [self._state[r] for r in rows]
        self.done = [self.done[r] for r in rows]

    def masks_along(self, ids: torch.Tensor) -> torch.Tensor:
        """[B, T, V] bool: the tokens allowed at each step of the given sequences (``ids`` [B, T], PAD after
        <END>), consuming them (a token the grammar forbids is consumed all the same)."""
        rows = []
        steps = ids.t().tolist()
        for t in range(ids.shape[1]):
            rows.append(self.mask())
            self.advance(steps[t])
        return torch.stack(rows, 1).to(ids.device)

    def advance(self, ids) -> None:
        """Consume one chosen token id per sequence."""
        states, after = self._states, self._states.after
        for b, i in enumerate(ids):
            if self.done[b]:
                continue
            i = int(i)
            s = self._state[b]
            nxt = after.get((s, i))
            if nxt is None:
                sig = self.sig[i] if 0 <= i < len(self.sig) else None
                if sig is None:  # <END> (or a special): the sequence is over
                    self.done[b] = True
                    continue
                stack, left, ends = states.keys[s]
                nxt = after[(s, i)] = states.of((*_apply(stack, left, sig), ends))
            self._state[b] = nxt


def gold_masks(out_tokens: list[str], queries: list[Abstracted], targets: torch.Tensor, max_depth: int = 4) -> torch.Tensor:
    """[B, T, V] masks along teacher-forced gold sequences (``targets`` [B, T] ids, PAD after <END>).

    A gold token the grammar would forbid (it cannot happen on the engine's data) is allowed, so the
    loss never sees an impossible target.
    """
    masks = DecodeConstraint(out_tokens, queries, max_depth).masks_along(targets)
    b, t = (targets != out_tokens.index(PAD_TOKEN)).nonzero(as_tuple=True)
    masks[b, t, targets[b, t]] = True
    return masks
