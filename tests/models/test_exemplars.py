"""The program prior (nsman/models/components/exemplars.py): the nearest training examples' step counts,
the beam reordered by it, the stages that write its examples, and the script for older checkpoints."""

from __future__ import annotations

import math

import pytest
import torch

from nsman.models.components.exemplars import ExemplarPrior, exemplar_of, filled_text, step_names
from nsman.models.components.seq2seq import END, SPECIALS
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


def _lit(weight: float, records: list[dict], candidates: int = 0) -> LitParser:
    words = sorted({t for r in records for t in abstract(r["words"], r["tags"]).tokens} - set(CONCEPT_TAGS))
    torch.manual_seed(0)
    lit = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + words, hidden=32, embed=16, prior_weight=weight,
                    prior_candidates=candidates).eval()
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


def test_retrieved_programs_are_the_nearest_examples_with_the_querys_phrases():
    prior = ExemplarPrior(EXAMPLES, k=4)
    q = ["count", "all", "the", "CAT", "please", "."]
    (near,) = prior.neighbours([q])
    assert near.tags.tolist() == [1 if t == "CAT" else 0 for t in CONCEPT_TAGS]
    got = prior.programs(near, 3)
    # only the examples of one CAT phrase can bind this query; the counting one is nearest
    assert got[0] == ["scene", "filter_category", "count"]
    assert len(got) == 2 and ["scene", "filter_category", "sort"] in got
    assert prior.programs(near, 1) == got[:1]
    (none,) = prior.neighbours([["is", "there", "a", "HREL", "thing", "?"]])
    assert prior.programs(none, 3) == []  # no example has that query's phrases


def test_seq2seq_scores_a_decoding_as_the_beam_does():
    from nsman.models.components.seq2seq import Seq2Seq

    torch.manual_seed(0)
    net = Seq2Seq(12, 9, 16, 8, 2, 0.0).eval()
    src = torch.tensor([[5, 6, 7, 4], [8, 9, 4, 0]])
    lengths = torch.tensor([4, 3])
    ids, scores, alpha = net.beam(src, lengths, 3, max_len=6)
    for j in range(3):
        total, att = net.score(src, lengths, ids[:, j])
        assert torch.allclose(total, scores[:, j], atol=1e-4)
        live = ids[:, j] != 0
        assert torch.allclose(att[live], alpha[:, j][live], atol=1e-5)


def test_retrieved_candidates_join_the_beam_scored_by_the_seq2seq(tiny_dataset):
    from nsman.scene.dataset import load_questions

    records = load_questions(tiny_dataset, "train")[:60]
    queries = [abstract(r["words"], r["tags"]) for r in records[:12]]
    lit = _lit(2.0, records)
    base = lit.parse_abstract_nbest(queries, 2)
    lit.hparams.prior_candidates = 4
    beams = lit.parse_abstract_nbest(queries, 2)
    prior = lit.prior
    added = 0
    for q, b0, b1, near in zip(queries, base, beams, prior.neighbours([q.tokens for q in queries])):
        assert 1 <= len(b1) <= 2 and [p.score for p in b1] == sorted((p.score for p in b1), reverse=True)
        retrieved = [p for p in b1 if tuple(p.tokens) not in {tuple(x.tokens) for x in b0}]
        allowed = {tuple(s) for s in prior.programs(near, 4)}
        assert all(tuple(step_names(p.tokens)) in allowed for p in retrieved)  # a nearest example's program
        added += len(retrieved)
        for p in retrieved:  # its score: the seq2seq's own log-probability + 2 x the log-prior
            src, lengths = lit._src([q])
            c = lit.constraint([q])
            seq = lit.out_vocab.encode(p.tokens) + [END]
            ids = torch.tensor([seq])
            masks = []
            for t in range(ids.shape[1]):
                masks.append(c.mask())
                c.advance(ids[:, t].tolist())
            lp, _ = lit.net.score(src, lengths, ids, torch.stack(masks, 1))
            want = float(lp[0]) + 2.0 * prior.score(near, [p.tokens])[0]
            assert math.isclose(p.score, want, rel_tol=1e-5, abs_tol=1e-3)
    assert added > 0  # an untrained decoder's beam lacks some of the examples' programs


def test_a_beam_the_decoder_is_sure_of_is_left_as_decoded_without_embedding(monkeypatch):
    from nsman.models.lit_parser import ParsedAbstract

    lit = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS), hidden=16, embed=8, prior_candidates=0)
    lit.hparams.exemplars = EXAMPLES
    q = abstract(["how", "many", "red", "metal", "things", "?"], ["O", "O", "B-COL", "B-MAT", "O", "O"])
    count = ["scene", "filter_color[COL]", "filter_material[MAT]", "count"]
    sort = count[:-1] + ["sort"]

    def beam(best: float):
        return [ParsedAbstract(sort, [], None, score=best), ParsedAbstract(count, [], None, score=best - 5.0)]

    embedded = []
    real = ExemplarPrior._embed
    monkeypatch.setattr(ExemplarPrior, "_embed", lambda self, t: embedded.append(len(t)) or real(self, t))
    sure = beam(math.log(0.995))  # above the default gate (0.99): as decoded, nothing embedded
    assert lit._reorder([q], [list(sure)], 4) == [sure] and embedded == []
    unsure = beam(math.log(0.9))
    (got,) = lit._reorder([q], [list(unsure)], 4)
    assert embedded and [p.score for p in got] == sorted((p.score for p in got), reverse=True)
    assert got[0].score != math.log(0.9)  # the prior was added
    lit.hparams.prior_gate = 1.0  # 1: every beam is consulted
    (again,) = lit._reorder([q], [beam(math.log(0.995))], 4)
    assert again[0].score != math.log(0.995)
