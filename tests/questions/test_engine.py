"""The question engine on sampled scenes: answers re-execute, tags cover the concept words, splits hold."""

from __future__ import annotations

import random
import zlib
from collections import Counter, defaultdict

import pytest

from nsman.domain.vocabulary import TAG_OF_KIND, vocabulary
from nsman.dsl import Program, execute
from nsman.questions.engine import AnswerBalancer, QuestionEngine
from nsman.questions.generate import sampled_scenes, scene_seed
from nsman.questions.template import default_templates
from nsman.questions.text import pluralise

OP_OF_KIND = {"category": "filter_category", "open": "filter_category", "color": "filter_color",
              "material": "filter_material", "relation": "relate", "location": "locate", "hyper": "hyper_relate"}


def no_balance() -> AnswerBalancer:
    return AnswerBalancer(bool_slack=10**9, ratio=1e9, slack=10**9)


def _generate(split: str, n_scenes: int, seed: int = 0):
    scenes = {s.scene_id: s for s in sampled_scenes(n_scenes, split, seed)}
    eng = QuestionEngine()
    recs = []
    for sid, s in scenes.items():
        recs += eng.generate_scene(s, random.Random(scene_seed(seed, sid)), 66, split)
    return scenes, recs, eng


@pytest.fixture(scope="module")
def train_data():
    return _generate("train", 32)


@pytest.fixture(scope="module")
def gen_data():
    return _generate("gen_test", 12)


def test_every_template_instantiates():
    scenes = list(sampled_scenes(12, "train", 7))
    eng = QuestionEngine(balancer=no_balance(), max_attempts=30)
    missing = []
    for temps in default_templates().values():
        for t in temps:
            rng = random.Random(zlib.crc32(t.key.encode()))
            if not any(eng.instantiate(t, s, rng, "train") is not None for s in scenes):
                missing.append(t.key)
    assert not missing, f"templates that never instantiated on 12 sampled scenes: {missing}"


def test_answers_reexecute(train_data):
    scenes, recs, eng = train_data
    assert len(recs) >= 2000
    assert eng.stats.disagreements == 0, eng.stats.disagreement_examples
    for r in recs:
        res = execute(r["program"], scenes[r["scene_id"]])
        assert res.ok, (r["program"], res.failure)
        assert res.answer_json() == r["answer"], r
        p = Program.parse(r["program"])
        assert p.tokens() == r["program_tokens"] and p.abstract_tokens() == r["program_abstract"]


def test_full_quota_and_fields(train_data):
    scenes, recs, _ = train_data
    per_scene = Counter(r["scene_id"] for r in recs)
    assert min(per_scene.values()) >= 60, per_scene.most_common()[-3:]
    fam = Counter(r["family"] for r in recs)
    assert set(fam) == set(default_templates())
    tasks = {r["task"] for r in recs}
    assert tasks == {"count", "exist", "query", "compare_number", "compare_attribute", "ref", "grasp"}
    assert len({r["id"] for r in recs}) == len(recs)


def _check_tags(r):
    vocab = vocabulary()
    words, tags = r["words"], r["tags"]
    assert len(words) == len(tags)
    covered = {}
    for s, e, kind, value, step in r["args"]:
        tag = TAG_OF_KIND[kind]
        assert tags[s] == f"B-{tag}" and all(t == f"I-{tag}" for t in tags[s + 1:e]), r
        for i in range(s, e):
            assert i not in covered, r
            covered[i] = kind
        phrase = " ".join(words[s:e])
        concept = vocab.concept(kind, value)
        assert phrase in concept.all_words or phrase in {pluralise(w) for w in concept.all_words}, (phrase, kind, value)
        tok = r["program_tokens"][step]
        assert tok == f"{OP_OF_KIND[kind]}[{value}]", (tok, kind, value)
    assert {i for i, t in enumerate(tags) if t != "O"} == set(covered), r
    n_arg_steps = sum("[" in t for t in r["program_tokens"])
    assert n_arg_steps == len(r["args"]), r
    assert len(r["abstract"]) == len(words) - sum(e - s - 1 for s, e, *_ in r["args"])


def test_iob_tags_cover_exactly_the_concept_words(train_data, gen_data):
    for r in train_data[1] + gen_data[1]:
        _check_tags(r)


def test_degenerate_words_rejected(train_data):
    """Single-object questions: dropping any attribute/location word breaks or changes the reference."""
    scenes, recs, _ = train_data
    checked = 0
    for r in recs:
        if not (r["family"] in ("zero_hop", "return") and r["task"] in ("ref", "grasp", "count")):
            continue
        toks = r["program_tokens"]
        if any(t.startswith(("relate", "hyper_relate", "same_", "and", "or")) for t in toks):
            continue  # several groups: a word may be needed for its own group yet not change the final answer
        for i, t in enumerate(toks):
            if not t.startswith(("filter_", "locate")):
                continue
            cut = toks[:i] + toks[i + 1:]
            if t.startswith("locate") and r["task"] != "count":
                cut = toks[:i] + ["unique"] + toks[i + 1:]
            res = execute(" ".join(cut), scenes[r["scene_id"]])
            assert not res.ok or res.answer_json() != r["answer"], (r["question"], " ".join(cut))
            checked += 1
    assert checked > 50


def test_yes_no_balanced_per_family(train_data):
    _, recs, _ = train_data
    by = defaultdict(Counter)
    for r in recs:
        if r["answer"] in ("yes", "no"):
            by[r["family"]][r["answer"]] += 1
    assert by
    for fam, c in by.items():
        n = c["yes"] + c["no"]
        if n >= 30:
            assert 0.4 <= c["yes"] / n <= 0.6, (fam, c)


def test_count_answers_spread(train_data):
    _, recs, _ = train_data
    c = Counter(r["answer"] for r in recs if r["task"] == "count")
    assert len(c) >= 4 and max(c.values()) / sum(c.values()) < 0.5, c


def test_gen_test_has_heldout_and_train_has_none(train_data, gen_data):
    vocab = vocabulary()
    held = {cw.word for cw in vocab.words(heldout=True)}
    held_seqs = {tuple(w.split()) for w in held} | {tuple(pluralise(w).split()) for w in held}
    for r in gen_data[1]:
        assert r["split"] == "gen_test" and r["split_kind"], r
        kinds = set()
        for s, e, kind, value, _ in r["args"]:
            phrase = " ".join(r["words"][s:e])
            c = vocab.concept(kind, value)
            if phrase in c.heldout or phrase in {pluralise(w) for w in c.heldout}:
                kinds.add(kind)
        assert kinds and sorted(kinds) == r["split_kind"], r
    for r in train_data[1]:
        assert r["split_kind"] is None
        w = tuple(r["words"])
        for seq in held_seqs:
            n = len(seq)
            assert not any(w[i:i + n] == seq for i in range(len(w) - n + 1)), (seq, r["question"])
    kinds = Counter(k for r in gen_data[1] for k in r["split_kind"])
    assert set(kinds) == {"category", "color", "material", "open"}, kinds


def test_deterministic_by_seed():
    a = _generate("val", 3, seed=5)[1]
    b = _generate("val", 3, seed=5)[1]
    c = _generate("val", 3, seed=6)[1]
    assert a == b
    assert [r["question"] for r in a] != [r["question"] for r in c]
