"""Interactive repair (paper, "Handling Failure via Interactivity", Fig. 9 there / Fig. 11 of the brief).

A :class:`Dialogue` holds one scene and an NSMAN model (the one inference object: parse, program,
execution). An instruction is answered with ``model.answer``; when a step fails the dialogue says
which step failed and why and asks a question back:

- ``unique`` got several objects: "There are 2 soda drinks (ids 3, 4): the red one or the blue
  one?" (the distinguishing attribute is queried from the backend for each candidate);
- ``unique`` got none: "I cannot find any blue mug. Which object do you mean?";
- a word the model does not know: "I don't know the word 'wug'. Which object is it? ...".

The user's answer is scanned for concepts of the concept memory (the vocabulary: colours,
materials, categories, instance names, locations; longest phrase first). The program is repaired
(the new concepts become ``filter_*`` steps before the failed ``unique``, a location replaces it
by ``locate``; for an empty set they replace the branch's filters; an unknown word is replaced by
the answer's concept words and the instruction parsed again) and execution continues. A finished
action goes to ``act(request, scene)`` (the robot, in ``scripts/interact.py``) when one is given.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from nsman.dsl.program import Program, Step

ATTRS = ("color", "material", "category")
KIND_STEP = {"color": "filter_color", "material": "filter_material", "category": "filter_category", "open": "filter_category"}


@dataclass
class Turn:
    """What the system says back after one user utterance."""

    text: str
    kind: str  # done | question | answer | failure
    program: Program | None = None
    result: Any = None  # ExecutionResult of the last execution
    action: Any = None  # ActionRequest when kind == "done"
    outcome: Any = None  # what act() returned (e.g. the robot's SkillOutcome)


@dataclass
class _Pending:
    why: str  # ambiguous | empty | unknown
    program: Program | None
    step: int | None
    text: str
    unknown: list[str] = field(default_factory=list)
    candidates: tuple[int, ...] = ()
    asked: tuple[str, ...] = ()  # the attribute the question asked about (reads an ambiguous answer word)


def concepts_in(text: str | list[str], prefer: tuple[str, ...] = ()) -> list[tuple[str, str, str]]:
    """(kind, concept, phrase) of every vocabulary concept phrase in ``text``, longest phrase first,
    left to right; relations and hyper-relations are skipped (feedback names an object). A phrase of
    several kinds ("orange": a colour and a fruit) takes the first kind in ``prefer`` it has."""
    from nsman.domain.vocabulary import vocabulary
    from nsman.domain.words import split_words

    words = [w.lower() for w in (split_words(text) if isinstance(text, str) else text)]
    vocab = vocabulary()
    found, i = [], 0
    while i < len(words):
        hit = None
        for n in range(min(4, len(words) - i), 0, -1):
            phrase = " ".join(words[i:i + n])
            hits = [cw for cw in vocab.lookup_any(phrase) if cw.kind in ("color", "material", "category", "open", "location")]
            hits.sort(key=lambda cw: prefer.index(cw.kind) if cw.kind in prefer else len(prefer))
            if hits:
                hit = (hits[0].kind, hits[0].concept, phrase, n)
            if hit:
                break
        if hit:
            found.append(hit[:3])
            i += hit[3]
        else:
            i += 1
    return found


class Dialogue:
    """``say(text) -> Turn``; scripted dialogues call it once per user line."""

    def __init__(self, model, scene, act: Callable | None = None, max_questions: int = 3, ask_when_relaxed: bool = True):
        self.model, self.scene, self.act = model, scene, act
        # a NeuralBackend may resolve an ambiguous unique by a clear leader (relax_unique); in a dialogue
        # the user is asked instead, as for any ambiguous unique
        self.ask_when_relaxed = ask_when_relaxed
        self.max_questions = max_questions
        self.pending: _Pending | None = None
        self.asked = 0
        self._asked: tuple[str, ...] = ()
        self.history: list[tuple[str, str]] = []

    def reset(self, scene=None) -> None:
        if scene is not None:
            self.scene = scene
        self.pending, self.asked = None, 0

    def say(self, text: str) -> Turn:
        turn = self._feedback(text) if self.pending is not None else self._instruction(text)
        self.history += [("user", text), ("system", turn.text)]
        return turn

    # -- first utterance ------------------------------------------------------------------------
    def _instruction(self, text: str) -> Turn:
        self.asked = 0
        r = self.model.answer(self.scene, text)
        unknown = self._unknown(r.words)
        if r.ok and unknown and r.program is not None:
            # an unknown word bound as a concept (the grounders would only guess): ask what it is
            used = [w for w in unknown if any(a is not None and w in str(a).split() for _, a in r.program.args())]
            if used:
                return self._ask(_Pending("unknown", r.program, None, text, used),
                                 f"I don't know the word{'s' if len(used) > 1 else ''} {', '.join(repr(w) for w in used)}. "
                                 "Which object is it? Tell me its colour, material or category.")
        if r.ok and self.ask_when_relaxed:
            relaxed = _relaxed_unique(r.execution)
            if relaxed is not None:
                step, ids = relaxed
                from nsman.dsl.executor import Failure

                f = Failure(step, "unique", f"{len(ids)} objects match (ids {', '.join(map(str, ids))})", ids, "ambiguous")
                q = self._which(r.program, f)
                return self._ask(_Pending("ambiguous", r.program, step, text, candidates=ids, asked=self._asked),
                                 f"Step {step} `unique`: {len(ids)} objects match (ids {', '.join(map(str, ids))}). {q}")
        if r.ok:
            return self._finish(r.program, r.execution)
        if unknown:
            return self._ask(_Pending("unknown", r.program, None, text, unknown),
                             f"I don't know the word{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(repr(w) for w in unknown)}. Which object is it? Tell me its colour, material or category.")
        return self._explain(r.program, r.execution, text, r.error)

    def _unknown(self, words: list[str]) -> list[str]:
        from nsman.domain.words import content_words

        known = _known_words(self.model)
        return [w for w in content_words(list(words or [])) if w not in known]

    def _explain(self, program, execution, text: str, error: str | None = None) -> Turn:
        f = None if execution is None else execution.failure
        if f is None or program is None:
            return Turn(f"Sorry: {error or 'I could not parse that'}", "failure", program, execution)
        if f.primitive == "unique" and f.kind in ("ambiguous", "empty"):
            what = _phrase(program, f.step) or _what(f.reason)
            if f.kind == "ambiguous":
                q = self._which(program, f)
                return self._ask(_Pending("ambiguous", program, f.step, text, candidates=f.objects, asked=self._asked),
                                 f"Step {f.step} `unique` failed: {f.reason}. {q}")
            return self._ask(_Pending("empty", program, f.step, text),
                             f"Step {f.step} `unique` failed: I cannot find any {what or 'such object'}. Which object do you mean?")
        return Turn(f"I cannot carry this out: {f}", "failure", program, execution)

    def _which(self, program: Program, f) -> str:
        """'There are 2 soda drinks: the red one or the blue one?' from the backend's attribute queries."""
        self._asked = ()
        what = _phrase(program, f.step, plural=True) or _what(f.reason) or "objects"
        values = self._attribute_values(program, f.objects)
        for attr in ATTRS:
            vals = [values.get(i, {}).get(attr) for i in f.objects]
            if None not in vals and len(set(vals)) == len(vals):
                self._asked = (attr,)
                words = [_word(attr, v) for v in vals]
                return f"There are {len(vals)} {what}: " + " or ".join(f"the {w} one" for w in words) + "?"
        return f"There are {len(f.objects)} {what} (ids {', '.join(map(str, f.objects))}): which one do you mean?"

    def _attribute_values(self, program: Program, ids) -> dict[int, dict[str, str]]:
        out: dict[int, dict[str, str]] = {}
        graph, feats, err = self.model._resolve(self.scene)
        if err is not None:
            return out
        backend = self.model.backend
        try:
            g = backend.bind(graph, program, features=feats) if self.model.neural else backend.bind(graph, program)
        except TypeError:
            g = backend.bind(graph, program)
        for oid in ids:  # the candidates' attributes as the backend grounds them
            row = graph.index_of.get(oid)
            if row is None:
                continue
            out[oid] = {}
            for attr in ATTRS:
                try:
                    out[oid][attr] = g.query(attr, row)
                except Exception:  # noqa: BLE001 - a backend without that query: not a distinguishing attribute
                    pass
        return out

    def _ask(self, pending: _Pending, text: str) -> Turn:
        self.asked += 1
        if self.asked > self.max_questions:
            self.pending = None
            return Turn(f"{text.split('.')[0]}. I give up after {self.max_questions} questions.", "failure", pending.program)
        self.pending = pending
        return Turn(text, "question", pending.program)

    # -- feedback -------------------------------------------------------------------------------
    def _feedback(self, text: str) -> Turn:
        p = self.pending
        found = concepts_in(text, prefer=p.asked)
        if p.why == "unknown":
            if not found:
                return self._ask(p, "I still did not hear a colour, material or category. Which object is it?")
            self.pending = None
            phrase = " ".join(ph for _, _, ph in found)
            words = re.findall(r"[\w'-]+|[^\w\s]", p.text)
            fixed, done = [], False
            for w in words:
                if w.lower() in p.unknown:
                    if not done:
                        fixed.append(phrase)
                        done = True
                    continue
                fixed.append(w)
            new_text = " ".join(fixed)
            r = self.model.answer(self.scene, new_text)
            if r.ok:
                turn = self._finish(r.program, r.execution)
                turn.text = f"(understood as: {new_text}) " + turn.text
                return turn
            return self._explain(r.program, r.execution, new_text, r.error)
        if not found:
            return self._ask(p, "I did not catch a colour, material, category or location in that. Which one do you mean?")
        program = repair(p.program, p.step, found, p.why)
        self.pending = None
        out, _graph, err = self.model.execute(program, self.scene)
        if err is not None or out is None:
            return Turn(f"Sorry: {err}", "failure", program, out)
        if out.ok:
            return self._finish(program, out)
        return self._explain(program, out, p.text)

    def _finish(self, program, execution) -> Turn:
        from nsman.dsl.primitives import Type

        self.pending = None
        if execution.answer_type is Type.ACTION:
            req = execution.answer
            outcome = self.act(req, self.scene) if self.act is not None else None
            msg = f"OK: {req.action}({', '.join(map(str, req.targets))}{', ' + req.relation if req.relation else ''})."
            if outcome is not None:
                msg += f" {getattr(outcome, 'message', '') or ('done' if getattr(outcome, 'ok', True) else 'it failed')}"
            return Turn(msg, "done", program, execution, req, outcome)
        return Turn(f"{execution.answer_json()}", "answer", program, execution)


def repair(program: Program, step: int, concepts: list[tuple[str, str, str]], why: str) -> Program:
    """The program with the feedback's concepts applied at the failed ``unique`` (step index)."""
    steps = list(program.steps)
    filters = [Step(KIND_STEP[k], c) for k, c, _ in concepts if k in KIND_STEP]
    locs = [c for k, c, _ in concepts if k == "location"]
    start = step
    if why == "empty":  # the feedback replaces the filters right before the failed unique
        while start > 0 and steps[start - 1].name.startswith("filter_"):
            start -= 1
        kept = [s for s in steps[start:step] if s.name not in {f.name for f in filters}]
        filters = kept + filters
    tail = [Step("locate", locs[0])] if locs else [steps[step]]
    new = steps[:start] + filters + tail + steps[step + 1:]
    return Program(tuple(new))


def _relaxed_unique(execution) -> tuple[int, tuple[int, ...]] | None:
    """(step, candidate ids) of a ``unique`` that took the clear best of several candidates."""
    for t in execution.trace:
        m = re.match(r"\d+ candidates \(([\d, ]+)\); took the clear best", t.note or "")
        if t.step.name == "unique" and m:
            return t.index, tuple(int(v) for v in m.group(1).split(","))
    return None


def _known_words(model) -> frozenset[str]:
    """The parser's known words (its input vocabulary and the concept lexicon)."""
    parser = model.parser
    if hasattr(parser, "known_words"):
        return frozenset(parser.known_words())
    from nsman.domain.vocabulary import vocabulary

    vocab = getattr(getattr(parser, "parser", None), "in_vocab", None)
    words = set(vocab.tokens) if vocab is not None else set()
    return frozenset(words | {w for cw in vocabulary().words() for w in cw.word.split()})


def _phrase(program: Program, step: int, plural: bool = False) -> str:
    """'blue mug' from the filter steps right before ``step`` (colour, material, category order)."""
    steps = program.steps
    k, got = step, {}
    while k > 0 and steps[k - 1].name.startswith("filter_"):
        k -= 1
        got[steps[k].name[len("filter_"):]] = steps[k].arg
    if not got:
        return ""
    words = [_word(a, got[a]) for a in ATTRS if a in got]
    if "category" not in got:
        words.append("objects" if plural else "object")
    elif plural:
        words[-1] = words[-1] + ("es" if words[-1].endswith(("s", "x", "ch", "sh")) else "s")
    return " ".join(words)


def _what(reason: str) -> str:
    m = re.search(r"match(?:es)? '([^']+)'", reason)
    if not m:
        return ""
    return m.group(1)


def _word(attr: str, value: str) -> str:
    from nsman.domain.vocabulary import vocabulary

    try:
        w = vocabulary().concept(attr, value).words[0]
        return getattr(w, "word", w)
    except Exception:  # noqa: BLE001 - an unknown value is said as it is
        return str(value)
