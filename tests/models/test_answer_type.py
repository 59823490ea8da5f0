"""The answer-type head: value types of programs and of gold answers, the set loss, the probability
floor, and decoding restricted to the types the head allows."""

from __future__ import annotations

import pytest
import torch

from nsman.dsl.primitives import Type
from nsman.models.components.answer_type import (
    ANSWER_TYPES,
    ROOT_CLASSES,
    TYPE_INDEX,
    AnswerTypeHead,
    answer_class,
    answer_type,
    set_nll,
    types_of_answer,
)
from nsman.models.components.grammar import DecodeConstraint, completable, ends_of
from nsman.models.components.seq2seq import SPECIALS, program_vocabulary
from nsman.models.components.tags import CONCEPT_TAGS, abstract
from nsman.models.lit_parser import Example, LitParser

TOKENS = program_vocabulary()


def _allowed(c: DecodeConstraint, b: int = 0) -> set[str]:
    return {t for t, ok in zip(TOKENS, c.allowed(b)) if ok}


def test_value_type_of_programs_and_answers():
    assert answer_type(["scene", "count"]) is Type.INT
    assert answer_type(("scene", "filter_category[CAT]", "unique", "grasp")) is Type.ACTION
    assert answer_type(["scene", "filter_color[red]", "unique", "query_material"]) is Type.MATERIAL
    with pytest.raises(ValueError, match="empty program"):
        answer_type([])
    with pytest.raises(ValueError, match="'teleport'"):
        answer_type(["scene", "teleport"])
    assert types_of_answer({"action": "grasp", "targets": [3], "relation": None}) == {Type.ACTION}
    assert types_of_answer("no") == {Type.BOOL}
    assert types_of_answer(4) == {Type.INT, Type.OBJ}  # a count and an object id look alike
    assert types_of_answer("plastic") == {Type.MATERIAL}
    assert types_of_answer("orange") == {Type.COLOR, Type.CATEGORY}  # a colour and a fruit
    with pytest.raises(ValueError, match="'florp'"):
        types_of_answer("florp")


def test_set_nll_is_cross_entropy_for_one_type_and_zero_for_all():
    torch.manual_seed(0)
    logits = torch.randn(3, len(ANSWER_TYPES))
    one = [frozenset({Type.INT}), frozenset({Type.BOOL}), frozenset({Type.OBJ})]
    gold = torch.tensor([TYPE_INDEX[next(iter(s))] for s in one])
    assert set_nll(logits, one).item() == pytest.approx(torch.nn.functional.cross_entropy(logits, gold).item(), rel=1e-5)
    assert set_nll(logits, [frozenset(ANSWER_TYPES)] * 3).item() == pytest.approx(0.0, abs=1e-6)
    two = [frozenset({Type.INT, Type.OBJ})] * 3
    assert set_nll(logits, two).item() < set_nll(logits, [frozenset({Type.INT})] * 3).item()


def test_floor_keeps_likely_types_and_always_the_best():
    p = torch.zeros(2, len(ANSWER_TYPES))
    p[0, TYPE_INDEX[Type.OBJ]], p[0, TYPE_INDEX[Type.INT]], p[0, TYPE_INDEX[Type.BOOL]] = 0.6, 0.35, 0.05
    p[1, :] = 1.0 / len(ANSWER_TYPES)
    head = AnswerTypeHead(5)
    rows = head.allowed(p, 0.2)
    assert rows[0] == {Type.OBJ, Type.INT}
    assert len(rows[1]) == 1  # nothing reaches the floor: the most probable type alone
    assert head.allowed(p, 0.0)[0] == set(ANSWER_TYPES)


def test_grammar_ends_a_program_only_in_an_allowed_type():
    q = abstract("grasp the mug".split(), "O O B-CAT".split())
    c = DecodeConstraint(TOKENS, [q, q, q], answers=[frozenset({Type.ACTION}), frozenset({Type.OBJ}), None])
    for t in ("scene", "filter_category[CAT]", "unique"):
        c.advance([TOKENS.index(t)] * 3)
    assert "grasp" in _allowed(c, 0) and "<END>" not in _allowed(c, 0) and "query_color" not in _allowed(c, 0)
    assert "<END>" in _allowed(c, 1) and "grasp" not in _allowed(c, 1)
    assert {"<END>", "grasp", "query_color"} <= _allowed(c, 2)
    c.reorder([1, 0, 2])  # beam search: the answer restriction moves with its row
    assert "<END>" in _allowed(c, 0) and "<END>" not in _allowed(c, 1)
    # told Bool, a count may not end the program: only a comparison with a second value can follow
    b = DecodeConstraint(TOKENS, [q], answers=[frozenset({Type.BOOL})])
    for t in ("scene", "filter_category[CAT]", "count"):
        b.advance([TOKENS.index(t)])
    assert _allowed(b) == {"scene"}
    assert not completable((), (0,) * len(CONCEPT_TAGS), answers=frozenset())
    # a set no program of the query can end in restricts nothing; a reachable one stays (exist: depth 1)
    assert DecodeConstraint(TOKENS, [q], answers=[frozenset()]).answers == [None]
    assert DecodeConstraint(TOKENS, [q], max_depth=1, answers=[frozenset({Type.BOOL})]).answers == [ends_of(frozenset({Type.BOOL}))]
    with pytest.raises(ValueError, match="2 entries for 1 queries"):
        DecodeConstraint(TOKENS, [q], answers=[None, None])


WORDS = ["how", "many", "things", "are", "there", "?", "grasp", "the"]


def _parser(**kw) -> LitParser:
    torch.manual_seed(0)
    return LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + WORDS, hidden=32, embed=16, answer_types=True, **kw)


def test_parser_trains_the_head_and_decodes_within_its_types():
    p = _parser()
    count_q = abstract("how many things are there ?".split(), ["O"] * 6)
    grasp_q = abstract("grasp the mug".split(), "O O B-CAT".split())
    ex = [Example(count_q, ("scene", "count"), {}),
          Example(grasp_q, ("scene", "filter_category[CAT]", "unique", "grasp"), {2: 2})]
    total, parts = p.supervised_loss(ex)
    assert parts["answer_loss"].item() > 0
    assert total.item() == pytest.approx((parts["ce"] + p.hparams.attn_weight * parts["attn_loss"]
                                          + p.hparams.answer_weight * parts["answer_loss"]).item(), rel=1e-5)
    opt = torch.optim.Adam(p.parameters(), lr=1e-2)
    for _ in range(60):
        opt.zero_grad()
        p.supervised_loss(ex)[0].backward()
        opt.step()
    assert p.answer_sets([count_q, grasp_q]) == [{Type.INT}, {Type.ACTION}]
    # the head, not the decoder, decides the type: told "Bool" for the count query, decoding obeys
    probs = torch.zeros(1, len(ANSWER_TYPES))
    probs[0, TYPE_INDEX[Type.BOOL]] = 1.0
    p.answer_probs = lambda queries: probs.expand(len(queries), -1)
    for parsed in (p.parse_abstract([count_q])[0], p.parse_abstract_nbest([count_q], 3)[0][0]):
        assert parsed.tokens and answer_type(parsed.tokens) is Type.BOOL, parsed.tokens
    # without the head nothing is restricted
    assert LitParser(in_vocab=p.in_vocab.tokens, hidden=32, embed=16).answer_sets([count_q]) == [None]


def test_roots_class_a_bool_or_action_program_by_its_last_primitive():
    assert answer_class(["scene", "count", "scene", "count", "greater"], roots=True) == "greater"
    assert answer_class(["scene", "count", "scene", "count", "greater"]) is Type.BOOL
    assert answer_class(("scene", "filter_category[CAT]", "unique", "grasp"), roots=True) == "grasp"
    assert answer_class(["scene", "count"], roots=True) is Type.INT
    assert Type.BOOL not in ROOT_CLASSES and Type.ACTION not in ROOT_CLASSES and "less" in ROOT_CLASSES
    # a yes / no answer does not say which comparison: every Bool root; an action names its own
    assert types_of_answer("yes", roots=True) == {"exist", "greater", "less", "equal_integer",
                                                  "equal_color", "equal_material", "equal_category"}
    assert types_of_answer({"action": "sort", "targets": [1, 2], "relation": None}, roots=True) == {"sort"}
    assert types_of_answer(4, roots=True) == {Type.INT, Type.OBJ}
    head = AnswerTypeHead(5, roots=True)
    assert head.out.out_features == len(ROOT_CLASSES)
    logits = torch.zeros(1, len(ROOT_CLASSES))
    assert set_nll(logits, [types_of_answer("no", roots=True)], head.classes).item() == pytest.approx(
        -torch.log(torch.tensor(7 / len(ROOT_CLASSES))).item(), rel=1e-5)


def test_grammar_ends_in_the_allowed_root_only():
    """greater / less / equal_integer share one signature (Int, Int -> Bool): a root set tells them apart, and
    the lookahead steers away from prefixes only another Bool root could end (exist after an ObjSet)."""
    q = abstract("are there more mugs than cups ?".split(), "O O O B-CAT O B-CAT O".split())
    c = DecodeConstraint(TOKENS, [q, q], answers=[frozenset({"greater"}), frozenset({Type.BOOL})])
    for t in ("scene", "filter_category[CAT]", "count", "scene", "filter_category[CAT]", "count"):
        c.advance([TOKENS.index(t)] * 2)
    assert "greater" in _allowed(c, 0) and not {"less", "equal_integer"} & _allowed(c, 0)
    assert {"greater", "less", "equal_integer"} <= _allowed(c, 1)
    e = DecodeConstraint(TOKENS, [q], answers=[frozenset({"greater"})])
    for t in ("scene", "filter_category[CAT]", "filter_category[CAT]"):
        e.advance([TOKENS.index(t)])
    assert "exist" not in _allowed(e)  # the phrases are bound: exist would end it, greater cannot follow
    none_left = (0,) * len(CONCEPT_TAGS)
    assert completable((Type.INT,), none_left, answers=frozenset({Type.BOOL}))  # ... scene count greater
    assert not completable((Type.INT,), none_left, answers=frozenset({"exist"}))  # a count is no exist's input
    with pytest.raises(ValueError, match="'count'"):
        ends_of(frozenset({"count"}))


def test_parser_with_roots_learns_the_comparison_from_its_words():
    torch.manual_seed(0)
    words = ["are", "there", "more", "fewer", "than", "?"]
    p = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + words, hidden=32, embed=16, answer_types=True,
                  answer_roots=True)
    more = abstract("are there more mugs than cups ?".split(), "O O O B-CAT O B-CAT O".split())
    fewer = abstract("are there fewer mugs than cups ?".split(), "O O O B-CAT O B-CAT O".split())
    prog = ("scene", "filter_category[CAT]", "count", "scene", "filter_category[CAT]", "count")
    ex = [Example(more, prog + ("greater",), {1: 3, 4: 5}), Example(fewer, prog + ("less",), {1: 3, 4: 5})]
    opt = torch.optim.Adam(p.parameters(), lr=1e-2)
    for _ in range(60):
        opt.zero_grad()
        p.supervised_loss(ex)[0].backward()
        opt.step()
    assert p.answer_sets([more, fewer]) == [{"greater"}, {"less"}]
    assert [x.tokens[-1] for x in p.parse_abstract([more, fewer])] == ["greater", "less"]
