"""Everyday rephrasings of training questions: same program, answer and concept phrases; other splits untouched."""

import json
import random
from collections import Counter

import pytest

from nsman.checkpoint import ConfigError
from nsman.domain.words import split_words
from nsman.dsl.program import parse_program
from nsman.questions.generate import generate_questions
from nsman.questions.paraphrase import RULES, abstract_of, paraphrase, paraphrase_records
from nsman.questions.text import abstract


def _read(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def train_records(tmp_path_factory):
    out = tmp_path_factory.mktemp("pp") / "train.jsonl"
    generate_questions("sampled:12", out, per_scene=66, seed=0, split="train", progress=False)
    return _read(out)


def _phrases(rec):
    return sorted((rec["words"][s:e], kind, value, step) for s, e, kind, value, step in rec["args"])


def test_a_rewrite_keeps_program_answer_phrases_and_tags(train_records):
    rng = random.Random(0)
    n = 0
    for r in train_records:
        p = paraphrase(r, rng)
        if p is None:
            continue
        n += 1
        assert p["program"] == r["program"] and p["answer"] == r["answer"]
        assert _phrases(p) == _phrases(r)  # every concept phrase, its kind, value and program step
        assert split_words(p["question"]) == p["words"]
        assert len(p["tags"]) == len(p["words"])
        for s, e, *_ in p["args"]:  # a phrase's span is its B- tag and I- tags, nothing else
            assert p["tags"][s].startswith("B-") and all(t.startswith("I-") for t in p["tags"][s + 1:e])
            assert e == len(p["tags"]) or not p["tags"][e].startswith("I-")
        assert p["abstract"] == abstract_of(p["words"], p["tags"])
        assert p["question"] != r["question"] and p["paraphrase"]
        parse_program(p["program"])
    assert n > len(train_records) // 3


def test_abstract_of_matches_the_engine_abstraction(train_records):
    for r in train_records[:200]:
        spans = [(s, e, i) for i, (s, e, *_) in enumerate(r["args"])]
        tags = [r["tags"][s][2:] for s, _, _ in spans]
        assert abstract_of(r["words"], r["tags"]) == abstract(r["words"], spans, tags.__getitem__)


def test_most_rules_fire_on_generated_questions(train_records):
    rng = random.Random(1)
    fired = Counter()
    for _ in range(3):
        for r in train_records:
            p = paraphrase(r, rng)
            if p:
                fired.update(p["paraphrase"].split("+"))
    engine_rules = [r.name for r in RULES if not r.tasks & {"pick_and_place", "sort"}]
    missing = [n for n in engine_rules if not fired[n]]
    assert len(missing) <= 3, missing  # (a few need rare templates)
    assert fired["post_superlative"] > 0


def test_concrete_frames():
    rec = {"task": "exist", "program": "scene filter_category[laptop] exist", "answer": True,
           "words": ["is", "there", "a", "laptop", "?"], "tags": ["O", "O", "O", "B-CAT", "O"],
           "args": [[3, 4, "category", "laptop", 1]], "question": "Is there a laptop?"}
    seen = {paraphrase(rec, random.Random(k))["question"] for k in range(60)}
    assert "Can you see a laptop?" in seen and "Do we have a laptop?" in seen
    assert not any("laptop" not in q for q in seen)
    q = {"task": "query", "program": "scene locate[closer] unique query_color", "answer": "red",
         "words": ["what", "color", "is", "the", "closest", "thing", "?"], "tags": ["O", "O", "O", "O", "B-LOC", "O", "O"],
         "args": [[4, 5, "location", "closer", 1]], "question": "What color is the closest thing?"}
    outs = {paraphrase(q, random.Random(k))["question"].lower() for k in range(200)}
    assert any("closest to me" in o for o in outs)
    assert any(o.startswith("tell me the colo") for o in outs)


def test_outnumber_always_reads_greater_and_anything_frames_existence(train_records):
    """"do A outnumber B" is only the rewrite of a ``greater`` comparison with A's phrases first in the program
    (a fewer question becomes "are A outnumbered by B"): one reading per frame for the parser to learn."""
    rng = random.Random(2)
    seen = Counter()
    for _ in range(4):
        for r in train_records:
            p = paraphrase(r, rng)
            if not p:
                continue
            q = p["question"].lower()
            if " outnumber " in q:
                assert p["program"].split()[-1] == "greater", q
            if " outnumbered by " in q:
                assert p["program"].split()[-1] == "less", q
            if "exist_anything" in p["paraphrase"]:
                assert p["program"].split()[-1] == "exist" and ("anything" in q or "something" in q or "any object" in q)
            seen.update(p["paraphrase"].split("+"))
    assert seen["compare_more"] and seen["compare_fewer"] and seen["exist_anything"]
    rec = {"task": "exist", "program": "scene filter_category[mug] unique relate[left] exist", "answer": True,
           "words": "are there any things left of the mug ?".split(), "tags": ["O"] * 4 + ["B-REL", "I-REL", "O", "B-CAT", "O"],
           "args": [[7, 8, "category", "mug", 1], [4, 6, "relation", "left", 3]], "question": "Are there any things left of the mug?"}
    outs = {paraphrase(rec, random.Random(k))["question"] for k in range(200)}
    assert "Is anything left of the mug?" in outs and "Is there something left of the mug?" in outs
    attrs = {"task": "exist", "program": "scene filter_color[red] scene filter_material[paper] or exist", "answer": True,
             "words": "are there any things that are red or paper ?".split(),
             "tags": ["O"] * 6 + ["B-COL", "O", "B-MAT", "O"],
             "args": [[6, 7, "color", "red", 1], [8, 9, "material", "paper", 3]], "question": "Are there any things that are red or paper?"}
    for k in range(60):  # attributes, not a relation: no "is anything red or paper"
        p = paraphrase(attrs, random.Random(k))
        assert p is None or "exist_anything" not in p["paraphrase"]


def test_ambiguous_comparisons_are_left_alone():
    # two "than"s: which one splits the comparison is ambiguous, so no compare rule applies
    words = "are there more §0 closer to the §1 than the §2 than §3 ?".split()
    tags = ["B-CAT" if w.startswith("§") else "O" for w in words]
    words = [w.replace("§", "x") for w in words]
    rec = {"task": "compare_number", "program": "scene count scene count greater", "answer": True, "words": words,
           "tags": tags, "args": [], "question": " ".join(words)}
    for k in range(30):
        p = paraphrase(rec, random.Random(k))
        assert p is None or not p["paraphrase"].startswith("compare_")


def test_generate_rephrases_train_only_and_leaves_the_rest_byte_identical(tmp_path):
    plain, pp = tmp_path / "plain.jsonl", tmp_path / "pp.jsonl"
    for split in ("val", "gen_test"):
        generate_questions("sampled:3", plain, per_scene=30, seed=2, split=split, progress=False)
        generate_questions("sampled:3", pp, per_scene=30, seed=2, split=split, progress=False, paraphrase=1.0)
        assert plain.read_bytes() == pp.read_bytes()
    generate_questions("sampled:4", plain, per_scene=30, seed=2, split="train", progress=False)
    summary = generate_questions("sampled:4", pp, per_scene=30, seed=2, split="train", progress=False, paraphrase=0.5)
    a, b = _read(plain), _read(pp)
    assert len(a) == len(b) and summary["paraphrased"] > 0
    changed = [(x, y) for x, y in zip(a, b) if x != y]
    assert len(changed) == summary["paraphrased"] == sum(1 for y in b if y.get("paraphrase"))
    assert all(x["program"] == y["program"] and x["id"] == y["id"] for x, y in changed)


def test_bad_share_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="paraphrase"):
        generate_questions("sampled:1", tmp_path / "q.jsonl", split="train", progress=False, paraphrase=1.5)
    with pytest.raises(ValueError, match="share"):
        paraphrase_records([], -0.1, random.Random(0))
