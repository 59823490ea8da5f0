"""Answer-type head: which type of value the query asks for, read from the tag-abstracted query.

The type of a program's value is the output type of its last primitive (Table 1 with our additions):
``Obj`` (a referring expression: ``unique`` / ``locate``), ``Action`` (``grasp`` / ``pick_and_place``),
``Int`` (``count``), ``Bool`` (exist and both compare families) and one ``Concept[...]`` per queried
attribute. The lead words of a query nearly fix it ("how many" -> Int, "grasp" -> Action, "what
colour" -> Concept[color]), while a long program's last steps are where the seq2seq decoder, trained
on a few hundred programs, goes wrong most: a grasp instruction decoded as ``... count greater``.

:class:`AnswerTypeHead` is a small classifier of its own (embedding, one-layer Bi-GRU, max-pool over
words, linear), trained with the parser from the same programs (the label is the program's value
type). With ``roots`` the head's classes are finer where the type says least: a ``Bool`` or an
``Action`` program is classed by its last primitive (``exist`` / ``greater`` / ``less`` /
``equal_integer`` / ``equal_<attribute>``; ``grasp`` / ``pick_and_place`` / ``sort``), the other types stay
classes of their own (:data:`ROOT_CLASSES`). "are there more ... than ..." and "are there fewer ..." are
both ``Bool`` programs of the same stack shape, so only the word "more" / "fewer", read at the first
step of a 15-step decoding, tells ``greater`` from ``less``; the seq2seq trained on 300 programs often
loses it (the supervised parser read 82 of 200 mini val more / fewer comparisons the other way round),
the head reads it at once. At decoding time the grammar (:class:`nsman.models.components.grammar.DecodeConstraint`) only
lets the program end in a type the head gives at least ``floor`` probability (its most probable type
always), so an uncertain head restricts nothing it is unsure of.

The REINFORCE stage, which reads no programs, goes on training the head from the gold *answers*:
:func:`types_of_answer` gives the types an answer can be a value of (an action's dict -> Action,
yes / no -> Bool, a concept name -> the Concept type of each kind that has it, an integer -> Int or
Obj: a count and an object id look alike), and :func:`set_nll` is the loss for such a set (for one
type, the plain cross-entropy the parser stage uses).
"""

from __future__ import annotations

import torch
from torch import nn

from nsman.dsl.primitives import ATTRIBUTES, CONCEPT_TYPE, PRIMITIVES, Type
from nsman.models.components.grammar import ROOTS, TERMINAL
from nsman.models.components.seq2seq import PAD

ANSWER_TYPES: tuple[Type, ...] = tuple(Type)
TYPE_INDEX: dict[Type, int] = {t: i for i, t in enumerate(ANSWER_TYPES)}
# the classes of a head with ``roots``: every non-terminal type, and each primitive with a terminal output
# (nothing consumes a Bool or an Action: that primitive is the program's last step)
ROOT_CLASSES: tuple[Type | str, ...] = tuple(t for t in Type if t not in TERMINAL) + tuple(n for t in TERMINAL for n in ROOTS[t])
AnswerClass = Type | str  # a value type, or (heads with roots) a terminal primitive's name


def answer_class(program_tokens: list[str] | tuple[str, ...], roots: bool = False) -> AnswerClass:
    """A program's class: its value type (:func:`answer_type`), or with ``roots`` its last primitive's
    name where that primitive's output is terminal (``Bool`` / ``Action``)."""
    t = answer_type(program_tokens)
    return program_tokens[-1].split("[", 1)[0] if roots and t in TERMINAL else t


def classes_of_types(types, roots: bool = False) -> frozenset:
    """The classes of a head for a set of value types (with ``roots``, a terminal type -> all its roots)."""
    if not roots:
        return frozenset(types)
    return frozenset(c for t in types for c in (ROOTS[t] if t in TERMINAL else (t,)))


def answer_type(program_tokens: list[str] | tuple[str, ...]) -> Type:
    """The type of a program's value: its last primitive's output (abstract or concrete tokens)."""
    if not program_tokens:
        raise ValueError("an empty program has no value")
    name = program_tokens[-1].split("[", 1)[0]
    if name not in PRIMITIVES:
        raise ValueError(f"unknown primitive {name!r} at the end of the program")
    return PRIMITIVES[name].output


def types_of_answer(answer, roots: bool = False) -> frozenset:
    """The value types a gold answer (a record's ``answer``, see ExecutionResult.answer_json) can have;
    with ``roots``, the classes of such a head (yes / no: every ``Bool`` root; an action: its own)."""
    from nsman.domain.vocabulary import vocabulary

    if isinstance(answer, dict) and "action" in answer:
        if roots and answer["action"] in ROOTS[Type.ACTION]:
            return frozenset({answer["action"]})
        return classes_of_types({Type.ACTION}, roots)
    if roots:
        return classes_of_types(types_of_answer(answer), True)
    if isinstance(answer, bool) or answer in ("yes", "no"):
        return frozenset({Type.BOOL})
    if isinstance(answer, int):
        return frozenset({Type.INT, Type.OBJ})
    if isinstance(answer, str):
        kinds = frozenset(CONCEPT_TYPE[a] for a in ATTRIBUTES if answer in vocabulary().concepts(a))
        if kinds:
            return kinds
    raise ValueError(f"answer {answer!r} is no value of any program type (an action, yes/no, an integer "
                     f"or a {'/'.join(ATTRIBUTES)} concept)")


def set_nll(logits: torch.Tensor, sets: list[frozenset], classes: tuple = ANSWER_TYPES) -> torch.Tensor:
    """Mean of -log P(class in set) over rows of ``logits`` [B, len(classes)]."""
    index = {c: i for i, c in enumerate(classes)}
    member = torch.zeros_like(logits, dtype=torch.bool)
    for b, types in enumerate(sets):
        for t in types:
            member[b, index[t]] = True
    logp = logits.log_softmax(-1)
    return -(logp.masked_fill(~member, float("-inf")).logsumexp(-1)).mean()


class AnswerTypeHead(nn.Module):
    """Over ``classes``: :data:`ANSWER_TYPES` (the value types) or :data:`ROOT_CLASSES` (``roots``)."""

    def __init__(self, n_in: int, embed: int = 64, hidden: int = 64, dropout: float = 0.1, roots: bool = False):
        super().__init__()
        self.roots = roots
        self.classes: tuple = ROOT_CLASSES if roots else ANSWER_TYPES
        self.embed = nn.Embedding(n_in, embed, padding_idx=PAD)
        self.gru = nn.GRU(embed, hidden, batch_first=True, bidirectional=True)
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(2 * hidden, len(self.classes))

    def forward(self, src: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Logits [B, len(self.classes)] of abstract queries ``src`` [B, S] (PAD-padded)."""
        x = self.drop(self.embed(src))
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu(), batch_first=True, enforce_sorted=False)
        h, _ = self.gru(packed)
        h, _ = nn.utils.rnn.pad_packed_sequence(h, batch_first=True, total_length=src.shape[1])
        h = h.masked_fill((src == PAD).unsqueeze(-1), float("-inf")).amax(1)
        return self.out(self.drop(h))

    def allowed(self, probs: torch.Tensor, floor: float) -> list[frozenset]:
        """Per row of ``probs`` [B, len(classes)]: the classes with probability >= ``floor``, and always the argmax."""
        out = []
        for row in probs.tolist():
            best = max(range(len(row)), key=row.__getitem__)
            out.append(frozenset(self.classes[i] for i, p in enumerate(row) if p >= floor or i == best))
        return out
