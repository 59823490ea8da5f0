"""NSMAN.answer / answer_batch: results by kind (answer, object, action), traces, and clear failure
messages (empty query, unknown words, a program the executor rejects, a scene without features).

The parser is a stub that returns fixed programs (the language parser has its own tests), so these
run in well under a second; the neural path uses a small untrained-but-real NeuralBackend over a
synthetic feature cache built by code."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nsman.data.features import SceneFeatures
from nsman.domain.vocabulary import vocabulary
from nsman.domain.words import split_words
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.program import parse_program
from nsman.models.components.seq2seq import SPECIALS, Vocab
from nsman.models.nsman import NSMAN, Result
from nsman.models.parser import ParseResult, query_error
from nsman.scene.sample import LayoutConfig, sample_layout


class StubParser:
    """``parse_batch`` with the real Parser's contract: a ParseResult per text, errors as messages."""

    def __init__(self, programs: dict[str, str | list[str]]):
        self.programs = programs  # text -> program, or the programs of a beam (most probable first)
        self.parser = type("P", (), {"in_vocab": Vocab(list(SPECIALS) + ["how", "many", "things", "the", "pick", "up"])})()

    def parse_batch(self, texts, tags=None, n_best=1):
        out = []
        for t in texts:
            words = split_words(t) if isinstance(t, str) else list(t)
            r = ParseResult(t if isinstance(t, str) else " ".join(t), words, ["O"] * len(words))
            r.error = query_error(words, frozenset(self.parser.in_vocab.tokens))  # the real Parser's rule
            if r.error is not None:
                pass
            elif t in self.programs:
                beam = self.programs[t] if isinstance(self.programs[t], list) else [self.programs[t]]
                r.program = parse_program(beam[0])
                r.alternatives = [parse_program(p) for p in beam[1:n_best]]
            else:
                r.error = "cannot parse the query: stub"
            out.append(r)
        return out


@pytest.fixture(scope="module")
def scene():
    return sample_layout(0, LayoutConfig(n_objects=6, mode="scattered"), scene_id="t_000000")


def _programs(scene):
    lone = next(o for o in scene.objects if [p.category for p in scene.objects].count(o.category) == 1)
    twin = [o.category for o in scene.objects]
    twin = next((c for c in twin if twin.count(c) > 1), None)
    progs = {
        "How many things are there?": "scene count",
        f"the {lone.category}": f"scene filter_category[{lone.category}] unique",
        f"pick up the {lone.category}": f"scene filter_category[{lone.category}] unique grasp",
        "how many the colour": "scene count query_color",  # ill-typed: query_color of an Int
    }
    if twin:
        progs[f"pick up the {twin}"] = f"scene filter_category[{twin}] unique grasp"
    return progs, lone, twin


def test_answers_by_kind_with_traces(scene):
    progs, lone, _ = _programs(scene)
    model = NSMAN(StubParser(progs), SymbolicBackend())
    texts = ["How many things are there?", f"the {lone.category}", f"pick up the {lone.category}"]
    res = model.answer_batch([scene] * 3, texts)
    assert [r.kind for r in res] == ["answer", "object", "action"]
    assert res[0].answer == len(scene) and res[0].ok
    assert res[1].answer == lone.id
    assert res[2].action.action == "grasp" and res[2].action.targets == (lone.id,)
    assert len(res[0].trace) == 2 and [t.step.name for t in res[2].trace] == ["scene", "filter_category", "unique", "grasp"]
    text = res[2].format()
    assert "question:" in text and "program:" in text and "step  3  grasp" in text and "answer:" in text
    single = model.answer(scene, "How many things are there?")
    assert isinstance(single, Result) and single.answer == len(scene)


def test_failures_are_messages_not_tracebacks(scene):
    progs, _, twin = _programs(scene)
    model = NSMAN(StubParser(progs), SymbolicBackend())
    empty = model.answer(scene, "")
    assert empty.kind == "failure" and empty.answer is None and "empty query" in empty.message
    unknown = model.answer(scene, "florp zindle wub?")
    assert unknown.kind == "failure" and "don't know any of these words" in unknown.message and "'florp'" in unknown.message
    bad = model.answer(scene, "how many the colour")
    assert bad.kind == "failure" and bad.failure.kind == "type" and "ill-typed" in bad.message and "query_color" in bad.message
    if twin:
        amb = model.answer(scene, f"pick up the {twin}")
        assert amb.kind == "failure" and "unique" in amb.message and "FAILED" in amb.format()
    no_graph = model.answer("t_000000", "How many things are there?")
    assert no_graph.kind == "failure" and "SceneGraph" in no_graph.message


def test_execution_guided_choice_takes_the_first_program_that_executes(scene):
    progs, lone, twin = _programs(scene)
    beam = [f"scene filter_category[{lone.category}] count query_color", f"scene filter_category[{lone.category}] unique"]
    progs = {**progs, "the things": beam}
    if twin:
        progs["the twins"] = [f"scene filter_category[{twin}] unique", f"scene filter_category[{twin}] unique query_color"]
    greedy = NSMAN(StubParser(progs), SymbolicBackend())
    guided = NSMAN(StubParser(progs), SymbolicBackend(), n_best=2)
    assert greedy.answer(scene, "the things").failure.kind == "type"  # one program: its failure
    r = guided.answer(scene, "the things")
    assert r.ok and r.answer == lone.id and str(r.program) == beam[1]  # the beam's next program executes
    if twin:  # no program of the beam executes: the most probable one's failure is explained
        r = guided.answer(scene, "the twins")
        assert r.kind == "failure" and "unique" in r.message and str(r.program) == progs["the twins"][0]


class ReadingBackend(SymbolicBackend):
    """The SymbolicBackend with NeuralBackend's ``readings`` hook: the unknown word 'florp' reads as each
    of ``candidates`` in turn (as NeuralBackend.readings lists a word's nearest concepts)."""

    def __init__(self, candidates, relax: bool = False):
        super().__init__()
        self.candidates, self.relax = candidates, relax

    def bind(self, scene, program=None):
        g = super().bind(scene, program)
        if self.relax:  # as the NeuralBackend's relax_unique: an empty set's "nearest miss" (here the first object)
            g.relax_unique = lambda mask: None if mask.any() else 0
        return g

    def readings(self, program, knows=None):
        if "florp" not in str(program) or (knows is not None and knows(("category", "open"), "florp")):
            return [program]
        return [parse_program(str(program).replace("florp", c)) for c in self.candidates]


def test_execution_guided_choice_tries_the_readings_of_unknown_words(scene):
    progs, lone, twin = _programs(scene)
    if twin is None:
        pytest.skip("the sampled scene has no repeated category")
    progs = {**progs, "pick up the florp": "scene filter_category[florp] unique grasp"}
    absent = next(c for c in vocabulary().values("category") if c not in {o.category for o in scene.objects})
    # the nearest reading matches nothing, the next names one object: that one answers
    r = NSMAN(StubParser(progs), ReadingBackend([absent, lone.category])).answer(scene, "pick up the florp")
    assert r.ok and r.action.targets == (lone.id,) and str(r.program) == f"scene filter_category[{lone.category}] unique grasp"
    assert r.readings == [("florp", lone.category)] and f"read:     'florp' as {lone.category}" in r.format()
    # the nearest reading is ambiguous (two objects): explained as such, no narrower reading taken instead
    r = NSMAN(StubParser(progs), ReadingBackend([twin, lone.category])).answer(scene, "pick up the florp")
    assert r.kind == "failure" and r.failure.kind == "ambiguous" and str(r.program) == f"scene filter_category[{twin}] unique grasp"
    # a reading answered only through a near miss (an empty filter relaxed) is kept while a later one
    # matches exactly, and given when none does
    r = NSMAN(StubParser(progs), ReadingBackend([absent, lone.category], relax=True)).answer(scene, "pick up the florp")
    assert r.action.targets == (lone.id,) and r.execution.near_misses == 0
    r = NSMAN(StubParser(progs), ReadingBackend([absent, absent], relax=True)).answer(scene, "pick up the florp")
    assert r.ok and r.execution.near_misses == 1 and str(r.program) == f"scene filter_category[{absent}] unique grasp"
    # no reading executes: the nearest reading's failure is explained, with the concept it read
    r = NSMAN(StubParser(progs), ReadingBackend([absent, absent])).answer(scene, "pick up the florp")
    assert r.kind == "failure" and r.failure.kind == "empty" and str(r.program) == f"scene filter_category[{absent}] unique grasp"
    # a program of known words is executed as it is (one reading: itself)
    r = NSMAN(StubParser(progs), ReadingBackend([twin])).answer(scene, f"pick up the {lone.category}")
    assert r.ok and r.action.targets == (lone.id,) and r.readings == [] and "read:" not in r.format()
    # another backend (GT perception) keeps the model's readings; without guidance the nearest reading runs
    model = NSMAN(StubParser(progs), ReadingBackend([lone.category, twin])).with_backend(SymbolicBackend())
    assert model.answer(scene, "pick up the florp").action.targets == (lone.id,)
    r = model.run(model.parse_batch(["pick up the florp"])[0], scene, guided=False)
    assert r.ok and str(r.program) == f"scene filter_category[{lone.category}] unique grasp"
    plain = NSMAN(StubParser(progs), SymbolicBackend())  # no readings: the unknown word fails, named
    r = plain.answer(scene, "pick up the florp")
    assert r.failure.kind == "concept" and "florp" in r.message


VISUAL_DIM = 12


@pytest.fixture(scope="module")
def neural_backend():
    """A real NeuralBackend over a tiny Grounders (hashing text model, untrained)."""
    from nsman.models.lit_grounders import LitGrounders
    from nsman.models.neural_backend import NeuralBackend

    torch.manual_seed(0)
    probe = LitGrounders(text_model="hashing")
    module = LitGrounders(visual_dim=VISUAL_DIM, text_dim=probe.memory.dim, text_model="hashing", joint_dim=16, spatial_dim=16)
    return NeuralBackend(module.model, {})


def test_neural_path_on_features_and_missing_features(scene, neural_backend):
    progs, lone, _ = _programs(scene)
    rng = np.random.default_rng(0)
    feats = SceneFeatures(scene.scene_id, torch.tensor(scene.ids),
                          torch.from_numpy(rng.standard_normal((len(scene), VISUAL_DIM)).astype("float32")),
                          torch.tensor(scene.boxes, dtype=torch.float32))
    model = NSMAN(StubParser(progs), neural_backend, {scene.scene_id: feats})
    r = model.answer(feats, "How many things are there?")
    assert r.ok and r.answer == len(scene)  # `scene count` needs no grounding
    assert model.answer(scene.scene_id, "How many things are there?").answer == len(scene)  # looked up by id
    obj = model.answer(feats, f"the {lone.category}")  # grounded by the (untrained) grounders: any outcome, no traceback
    assert obj.kind in ("object", "failure") and obj.message
    missing = model.answer("val_999999", "How many things are there?")
    assert missing.kind == "failure" and "no cached features" in missing.message and "extract_features" in missing.message


def test_the_trace_shows_what_the_parser_read_differently(scene):
    """Spelling corrections and references (ParseResult.corrections / rewrites) are in the Result and its trace."""
    progs, lone, _ = _programs(scene)

    class Rewriting(StubParser):
        def parse_batch(self, texts, tags=None, n_best=1):
            out = super().parse_batch(texts, tags, n_best)
            for r in out:
                r.corrections, r.rewrites = {2: ("thigns", "things")}, [("it", "the mug")]
            return out

    r = NSMAN(Rewriting(progs), SymbolicBackend()).answer(scene, "How many things are there?")
    assert r.ok and r.rewrites == [("thigns", "things"), ("it", "the mug")]
    assert "reading:  'thigns' as 'things', 'it' as 'the mug'" in r.format()
    plain = NSMAN(StubParser(progs), SymbolicBackend()).answer(scene, "How many things are there?")
    assert plain.rewrites == [] and "reading:" not in plain.format()
