"""The program prior (nsman/models/components/exemplars.py): the nearest training examples' step counts,
the beam reordered by it, the stages that write its examples, and the script for older checkpoints."""

from __future__ import annotations

import math

import pytest
import torch

from nsman.models.components.exemplars import ExemplarPrior, exemplar_of, filled_text, step_names
from nsman.models.components.seq2seq import SPECIALS
from nsman.models.components.tags import CONCEPT_TAGS, abstract
from nsman.models.lit_parser import LitParser

EXAMPLES = [
    exemplar_of("how many CAT are there ?".split(), ["scene", "filter_category[CAT]", "count"]),
    exemplar_of("count the COL objects .".split(), ["scene", "filter_color[COL]", "count"]),
    exemplar_of("sort all the CAT .".split(), ["scene", "filter_category[CAT]", "sort"]),
    exemplar_of("put every COL thing away .".split(), ["scene", "filter_color[COL]", "sort"]),
    exemplar_of("pick up the LOC CAT .".split(), ["scene", "filter_category[CAT]", "locate[LOC]", "grasp"]),
    exemplar_of("grasp the CAT of the same colour as the CAT .".split(),
                ["scene", "filter_category[CAT]", "unique", "same_color", "filter_category[CAT]", "unique", "grasp"]),
]


def test_stored_form_and_filled_text():
    assert exemplar_of(["how", "many", "CAT", "?"], ["scene", "filter_category[CAT]", "count"]) == [
        "how many CAT ?", "scene filter_category count"]
    assert step_names(["scene", "relate[REL]", "unique"]) == ["scene", "relate", "unique"]
    assert filled_text(["is", "the", "COL", "CAT", "REL", "the", "CAT", "?"]) == "is the red mug left of the bowl ?"


def test_nearest_examples_prefer_the_steps_the_phrasing_asks_for():
    prior = ExemplarPrior(EXAMPLES, k=4, temperature=0.05)
    count = ["scene", "filter_category[CAT]", "count"]
    sort = ["scene", "filter_category[CAT]", "sort"]
    (c, s), = prior.log_prior([["could", "you", "count", "all", "the", "CAT", "for", "me", "?"]], [[count, sort]])
    assert c > s + 1.0, (c, s)
    # "the mug that's furthest right": the location's steps, not a detour through same_color
    direct = ["scene", "filter_category[CAT]", "locate[LOC]", "grasp"]
    detour = ["scene", "filter_category[CAT]", "unique", "same_color", "locate[LOC]", "grasp"]
    (d, x), = prior.log_prior([["grab", "the", "CAT", "that", "'s", "LOC", "."]], [[direct, detour]])
    assert d > x, (d, x)
    assert all(v <= 0.0 for v in (c, s, d, x))  # a sum of log-probabilities


def test_bad_settings_and_no_examples_are_clear_errors():
    with pytest.raises(ValueError, match="no exemplars"):
        ExemplarPrior([])
    with pytest.raises(ValueError, match="temperature"):
        ExemplarPrior(EXAMPLES, temperature=0.0)


def _lit(weight: float, records: list[dict]) -> LitParser:
    words = sorted({t for r in records for t in abstract(r["words"], r["tags"]).tokens} - set(CONCEPT_TAGS))
    torch.manual_seed(0)
    lit = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + words, hidden=32, embed=16, prior_weight=weight).eval()
    assert lit.add_exemplars(records) == len(records) and lit.add_exemplars(records) == 0  # once each
    return lit


def test_beam_is_reordered_by_log_probability_plus_weighted_prior(tiny_dataset):
    from nsman.scene.dataset import load_questions

    records = load_questions(tiny_dataset, "train")[:60]
    queries = [abstract(r["words"], r["tags"]) for r in records[:12]]
    plain = _lit(0.0, records)
    assert plain.prior is None  # weight 0: the beam's own order
    base = plain.parse_abstract_nbest(queries, 4)
    heavy = _lit(50.0, records)
    assert heavy.prior is not None and len(heavy.prior) == len(records)
    beams = heavy.parse_abstract_nbest(queries, 4)
    lp = heavy.prior.log_prior([q.tokens for q in queries], [[p.tokens for p in b] for b in base])
    moved = 0
    for b0, b1, row in zip(base, beams, lp):
        assert sorted(map(tuple, (p.tokens for p in b0))) == sorted(map(tuple, (p.tokens for p in b1)))  # same programs
        want = {tuple(p.tokens): p.score + 50.0 * v for p, v in zip(b0, row)}
        assert [p.score for p in b1] == sorted((p.score for p in b1), reverse=True)
        for p in b1:
            assert math.isclose(p.score, want[tuple(p.tokens)], rel_tol=1e-6, abs_tol=1e-4)
        moved += b0[0].tokens != b1[0].tokens
    assert moved > 0  # an untrained decoder's order is not the examples'


def test_a_beam_the_prior_cannot_tell_apart_is_left_alone_without_embedding(monkeypatch):
    prior = ExemplarPrior(EXAMPLES)
    a = ["scene", "filter_color[COL]", "filter_material[MAT]", "count"]
    b = ["scene", "filter_material[MAT]", "filter_color[COL]", "count"]  # the same steps in another order
    assert not prior.distinguishes([a, b]) and prior.distinguishes([a, b[:-1] + ["exist"]])
    lit = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS), hidden=16, embed=8)
    lit.hparams.exemplars = EXAMPLES
    monkeypatch.setattr(ExemplarPrior, "_embed", lambda self, t: (_ for _ in ()).throw(AssertionError("embedded")))
    from nsman.models.lit_parser import ParsedAbstract

    beam = [ParsedAbstract(a, [], None, score=-1.0), ParsedAbstract(b, [], None, score=-2.0)]
    q = abstract(["how", "many", "red", "metal", "things", "?"], ["O", "O", "B-COL", "B-MAT", "O", "O"])
    assert lit._reorder([q], [list(beam)]) == [beam] and [p.score for p in beam] == [-1.0, -2.0]
