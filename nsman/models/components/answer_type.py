"""Answer-type head: which type of value the query asks for, read from the tag-abstracted query.

The type of a program's value is the output type of its last primitive (Table 1 with our additions):
``Obj`` (a referring expression: ``unique`` / ``locate``), ``Action`` (``grasp`` / ``pick_and_place``),
``Int`` (``count``), ``Bool`` (exist and both compare families) and one ``Concept[...]`` per queried
attribute. The lead words of a query nearly fix it ("how many" -> Int, "grasp" -> Action, "what
colour" -> Concept[color]), while a long program's last steps are where the seq2seq decoder, trained
on a few hundred programs, goes wrong most: a grasp instruction decoded as ``... count greater``.

:class:`AnswerTypeHead` is a small classifier of its own (embedding, one-layer Bi-GRU, max-pool over
words, linear), trained with the parser from the same programs (the label is the program's value
type). At decoding time the grammar (:class:`nsman.models.components.grammar.DecodeConstraint`) only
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
from nsman.models.components.seq2seq import PAD

ANSWER_TYPES: tuple[Type, ...] = tuple(Type)
TYPE_INDEX: dict[Type, int] = {t: i for i, t in enumerate(ANSWER_TYPES)}


def answer_type(program_tokens: list[str] | tuple[str, ...]) -> Type:
    """The type of a program's value: its last primitive's output (abstract or concrete tokens)."""
    if not program_tokens:
        raise ValueError("an empty program has no value")
    name = program_tokens[-1].split("[", 1)[0]
    if name not in PRIMITIVES:
        raise ValueError(f"unknown primitive {name!r} at the end of the program")
    return PRIMITIVES[name].output


def types_of_answer(answer) -> frozenset[Type]:
    """The value types a gold answer (a record's ``answer``, see ExecutionResult.answer_json) can have."""
    from nsman.domain.vocabulary import vocabulary

    if isinstance(answer, dict) and "action" in answer:
        return frozenset({Type.ACTION})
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


def set_nll(logits: torch.Tensor, sets: list[frozenset[Type]]) -> torch.Tensor:
    """Mean of -log P(type in set) over rows of ``logits`` [B, len(ANSWER_TYPES)]."""
    member = torch.zeros_like(logits, dtype=torch.bool)
    for b, types in enumerate(sets):
        for t in types:
            member[b, TYPE_INDEX[t]] = True
    logp = logits.log_softmax(-1)
    return -(logp.masked_fill(~member, float("-inf")).logsumexp(-1)).mean()


class AnswerTypeHead(nn.Module):
    def __init__(self, n_in: int, embed: int = 64, hidden: int = 64, dropout: float = 0.1):
        super().__init__()
        self.embed = nn.Embedding(n_in, embed, padding_idx=PAD)
        self.gru = nn.GRU(embed, hidden, batch_first=True, bidirectional=True)
        self.drop = nn.Dropout(dropout)
        self.out = nn.Linear(2 * hidden, len(ANSWER_TYPES))

    def forward(self, src: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Logits [B, len(ANSWER_TYPES)] of abstract queries ``src`` [B, S] (PAD-padded)."""
        x = self.drop(self.embed(src))
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths.cpu(), batch_first=True, enforce_sorted=False)
        h, _ = self.gru(packed)
        h, _ = nn.utils.rnn.pad_packed_sequence(h, batch_first=True, total_length=src.shape[1])
        h = h.masked_fill((src == PAD).unsqueeze(-1), float("-inf")).amax(1)
        return self.out(self.drop(h))

    @staticmethod
    def allowed(probs: torch.Tensor, floor: float) -> list[frozenset[Type]]:
        """Per row of ``probs`` [B, T]: the types with probability >= ``floor``, and always the argmax."""
        out = []
        for row in probs.tolist():
            best = max(range(len(row)), key=row.__getitem__)
            out.append(frozenset(ANSWER_TYPES[i] for i, p in enumerate(row) if p >= floor or i == best))
        return out
