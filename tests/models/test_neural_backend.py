"""NeuralBackend: same interface as SymbolicBackend, batched grounding, unseen words, embedding hook."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nsman.data.features import detection_scene, feature_cache_path, load_feature_cache
from nsman.dsl.answers import answers_match
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.models.neural_backend import NeuralBackend
from nsman.scene.dataset import read_jsonl
from nsman.scene.io import load_scene
from tests.models.grounding_fixture import ENCODER, trained_tiny

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def setup():
    ckpt, data, _ = trained_tiny()
    cache = load_feature_cache(feature_cache_path(data, ENCODER, "gt", "val"))
    scenes = {sid: load_scene(data / "scenes" / "val" / sid / "scene.json") for sid in cache.scenes}
    return NeuralBackend.from_checkpoint(ckpt, cache.scenes), cache, scenes, read_jsonl(data / "questions" / "val.jsonl")


def test_ground_truth_programs_mostly_agree_with_the_symbolic_backend(setup):
    backend, cache, scenes, questions = setup
    ok = sum(
        answers_match(execute(q["program"], detection_scene(cache[q["scene_id"]]), backend).answer_json(), q["answer"])
        for q in questions
    )
    assert ok / len(questions) >= 0.8, ok / len(questions)


def test_batched_and_step_by_step_grounding_give_the_same_answers(setup):
    backend, cache, _, questions = setup
    single = NeuralBackend(backend.g, backend.features, batched=False)
    for q in questions[:80]:
        scene = detection_scene(cache[q["scene_id"]])
        a, b = execute(q["program"], scene, backend), execute(q["program"], scene, single)
        assert a.answer_json() == b.answer_json() and (a.failure is None) == (b.failure is None), q["program"]


def test_bind_groups_grounding_steps_into_one_pass_per_grounder(setup):
    backend, cache, _, _ = setup
    sid = next(iter(cache.scenes))
    prog = "scene filter_color[red] scene filter_color[blue] or scene filter_category[mug] unique relate[left] and count"
    from nsman.dsl.program import parse_program

    g = NeuralBackend(backend.g, backend.features).bind(detection_scene(cache[sid]), parse_program(prog))
    assert set(g.sims["color"]) == {"red", "blue"} and set(g.sims["category"]) == {"mug"}
    assert list(g.rel_logits) == ["R:left"] and not g.hyp_logits


def test_an_unseen_synonym_grounds_with_no_code_change(setup):
    """'yellowish' / 'greenish' ... are in no vocabulary and never trained on: the text model embeds
    them near their concept and the grounder returns (mostly) the objects of that colour."""
    backend, cache, scenes, _ = setup
    sym = SymbolicBackend()
    hits = total = 0
    for word, value in (("yellowish", "yellow"), ("greenish", "green"), ("reddish", "red"), ("blueish", "blue")):
        assert backend.memory.value_of(("color",), word) is None  # really unseen
        for sid, feats in cache.scenes.items():
            det = detection_scene(feats)
            pred = execute(f"scene filter_color[{word}]", det, backend).answer
            gold = execute(f"scene filter_color[{value}]", scenes[sid], sym).answer
            hits += pred == gold
            total += 1
    assert hits / total >= 0.75, hits / total


def test_unknown_words_read_as_their_nearest_concepts(setup):
    """An argument the memory does not know grounds as its nearest concept (``unseen="snap"``) or as its
    own text embedding (``"embed"``); ``readings`` lists the program under its nearest concepts."""
    from nsman.dsl.program import parse_program

    backend, cache, _, _ = setup
    mem = backend.memory
    cat = ("category", "open")
    assert mem.resolve(("material",), "shinyish") is None and mem.resolve(cat, "mugish") is None  # really unknown
    near = backend.nearest_values(("material",), "shinyish")
    assert len(near) == 3 and len(set(near)) == 3 and set(near) <= set(mem.values("material"))
    keys, mat = mem.matrix(("material",))
    sims = torch.nn.functional.cosine_similarity(mat, mem.embed_words(["shinyish"])[0][None], dim=-1)
    assert near[0] == keys[int(sims.argmax())][1]  # the memory's own nearest concept
    assert backend.knows(("material",), "metal") and backend.knows(("color",), "yellowish")  # a colour name is known
    assert not backend.knows(("material",), "shinyish")
    known = parse_program("scene filter_color[yellowish] filter_material[metal] locate[left of] count")
    assert backend.readings(known) == [known]  # known words only: the program itself
    # another backend's notion of known words (GT perception: the SymbolicBackend knows held-out 'tin')
    tin = parse_program("scene filter_material[tin] count")
    assert len(backend.readings(tin)) == 3 and backend.readings(tin, knows=SymbolicBackend().knows) == [tin]
    one = backend.readings(parse_program("scene filter_material[shinyish] count"))
    assert [str(p) for p in one] == [f"scene filter_material[{c}] count" for c in near]
    two = backend.readings(parse_program("scene filter_material[shinyish] filter_category[mugish] count"))
    assert len(two) == NeuralBackend.MAX_READINGS
    assert str(two[0]) == f"scene filter_material[{near[0]}] filter_category[{backend.nearest_values(cat, 'mugish')[0]}] count"
    embed = NeuralBackend(backend.g, backend.features, unseen="embed")
    for _sid, feats in list(cache.scenes.items())[:5]:
        det = detection_scene(feats)
        assert (execute("scene filter_material[shinyish]", det, backend).answer
                == execute(f"scene filter_material[{near[0]}]", det, backend).answer)
        assert torch.equal(embed.bind(det)._embed(("material",), "shinyish"), mem.embed_words(["shinyish"])[0])
        assert torch.equal(backend.bind(det)._embed(("material",), "shinyish"), mem.embed_word(("material",), near[0]))
    with pytest.raises(ValueError, match="unseen"):
        NeuralBackend(backend.g, backend.features, unseen="guess")


def test_a_spatial_phrase_reads_first_as_the_concepts_its_words_name(setup):
    """Text embeddings put "on the far right" next to left; the phrase's own words decide first, the last first."""
    backend, _, _, _ = setup
    loc = ("location",)
    assert backend.nearest_values(loc, "on the far right")[0] == "right"
    far_left = backend.nearest_values(loc, "furthest to the left")
    assert far_left[:2] == ["left", "further"] and len(far_left) == backend.n_readings == len(set(far_left))
    plain = [v for _, v in backend.memory.most_similar(loc, "at the very back", backend.n_readings)]
    assert backend.nearest_values(loc, "at the very back") == plain  # no word of it names a location
    cat = ("category", "open")
    assert backend.nearest_values(cat, "tall mug") == [v for _, v in backend.memory.most_similar(cat, "tall mug", 3)]
    # pick_and_place's side is read too ("drop it on the left of the book")
    from nsman.dsl.program import parse_program

    place = parse_program("scene filter_category[pen] unique scene filter_category[book] unique pick_and_place[on the left of]")
    assert str(backend.readings(place)[0]).endswith("pick_and_place[left]")
    known = parse_program("scene filter_category[pen] unique scene filter_category[book] unique pick_and_place[left of]")
    assert backend.readings(known) == [known]


def test_readings_follow_a_concept_taught_later(setup):
    """The nearest concepts are recomputed when the memory changes (a concept taught in a dialogue)."""
    from nsman.dsl.program import parse_program

    backend, _, _, _ = setup
    fresh = NeuralBackend(backend.g, backend.features)
    prog = parse_program("scene filter_material[gleamium] count")
    assert "gleamium" not in str(fresh.readings(prog)[0])
    assert "gleamium" not in fresh.nearest_values(("material",), "gleamium")
    mem = fresh.memory
    saved = {k: (list(t.values), list(t.words), list(t.heldout), t.embeddings) for k, t in mem.tables.items()}
    try:
        mem.add("material", "gleamium", ["gleamium"])
        assert fresh.nearest_values(("material",), "gleamium")[0] == "gleamium"  # not the list cached before
        assert fresh.readings(prog) == [prog]  # now a known word: the program itself
    finally:
        for k, (v, w, h, e) in saved.items():
            t = mem.tables[k]
            t.values, t.words, t.heldout, t.embeddings = v, w, h, e
        mem.version += 1


def test_precomputed_argument_embeddings_hook(setup):
    backend, cache, scenes, _ = setup
    red = backend.memory.embed_word(("color",), "red")
    for _sid, feats in list(cache.scenes.items())[:5]:
        det = detection_scene(feats)
        from nsman.dsl.program import parse_program

        p = parse_program("scene filter_color[the span] count")
        g = backend.bind(det, p, embeddings={"the span": red})
        via_hook = int(g.filter("color", np.ones(g.n, bool), "the span").sum())
        assert via_hook == execute("scene filter_color[red] count", det, backend).answer


def test_query_and_relations_on_detections(setup):
    backend, cache, scenes, _ = setup
    sym = SymbolicBackend()
    agree = total = 0
    for sid, feats in cache.scenes.items():
        det, gt = detection_scene(feats), scenes[sid]
        g, s = backend.bind(det), sym.bind(gt)
        for row, oid in enumerate(det.ids):
            grow = gt.index_of[int(oid)]
            agree += g.query("color", row) == s.query("color", grow)
            gl = np.array([gt.index_of[int(i)] for i in det.ids])
            agree += np.array_equal(g.relate("left", row), s.relate("left", grow)[gl])
            total += 2
    assert agree / total >= 0.85, agree / total


@pytest.mark.slow
def test_heldout_vocabulary_words_ground_through_minilm():
    """With the real text model (MiniLM), the vocabulary's held-out colour / material / category words,
    never seen in training, ground to (mostly) the objects of their concept."""
    from nsman.domain.vocabulary import vocabulary

    ckpt, data, _ = trained_tiny(text_model="minilm")
    cache = load_feature_cache(feature_cache_path(data, ENCODER, "gt", "val"))
    scenes = {sid: load_scene(data / "scenes" / "val" / sid / "scene.json") for sid in cache.scenes}
    backend, sym = NeuralBackend.from_checkpoint(ckpt, cache.scenes), SymbolicBackend()
    rates = []
    for kind in ("color", "material", "category"):
        for c in vocabulary().concepts(kind).values():
            for w in c.heldout:
                if w.replace(" ", "_") == c.value:  # 'soda can' spells the value soda_can itself
                    continue
                assert backend.memory.value_of((kind,), w) is None
                hits = [execute(f"scene filter_{kind}[{w}]", detection_scene(cache[s]), backend).answer
                        == execute(f"scene filter_{kind}[{c.value}]", scenes[s], sym).answer for s in cache.scenes]
                rates.append(sum(hits) / len(hits))
    assert np.mean(rates) >= 0.6, rates


@pytest.mark.parametrize("gamma", [None, 0.01])
def test_rivals_and_competitive_filters_keep_what_no_rival_concept_explains_better(setup, gamma):
    """filter_rule=rivals (default): n is kept for c when F(n, c) >= F(n, c') for every trained rival c'
    (never c's compatible concepts: a category and its instances), whatever the other members score;
    filter_rule=compete also requires n within gamma of the best member (Table 1). Both can return
    several objects or none. A tiny gamma makes the two rules differ."""
    backend, cache, _, _ = setup
    g = backend.g
    assert backend.filter_rule == "rivals"
    assert g.concept_compat, "calibration stores the concept compatibility table"
    cat = g.concept_compat["category"]
    some_instance = next(k for k in cat if k.startswith("open:"))
    assert any(c.startswith("category:") for c in cat[some_instance])  # an instance is compatible with its category
    saved_gamma = g.gamma
    try:
        g.gamma = saved_gamma if gamma is None else gamma
        compete = NeuralBackend(g, backend.features, filter_rule="compete")
        margin = NeuralBackend(g, backend.features, filter_rule="margin")
        sid = next(iter(cache.scenes))
        scene = detection_scene(cache[sid])
        gr, gc, gm = NeuralBackend(g, backend.features).bind(scene), compete.bind(scene), margin.bind(scene)
        every = np.ones(len(scene), dtype=bool)
        half = every.copy()
        half[::2] = False
        differ = 0
        for attr in ("color", "material", "category"):
            keys, mat = g.concept_matrix(attr)
            for kind, value in keys[:6]:
                rows = g.competitors(attr, (kind, value))
                if rows is None:
                    continue
                assert keys.index((kind, value)) not in rows
                sims = g.visual[attr](gc._visual(), mat).detach().numpy()
                own = sims[:, keys.index((kind, value))]
                rival = own >= sims[:, rows].max(1)
                for mask in (every, half):
                    within = own >= own[mask].max() - g.gamma - 1e-6
                    assert np.array_equal(gr.filter(attr, mask, value), rival & mask)
                    assert np.array_equal(gc.filter(attr, mask, value), rival & mask & within)
                    differ += int(not np.array_equal(rival & mask, rival & mask & within))
                assert not gr.filter(attr, ~every, value).any() and not gc.filter(attr, ~every, value).any()
            # the margin rule keeps the best member whenever the floor allows; all stay masks of the scene
            assert gm.filter(attr, every, keys[0][1]).shape == every.shape
        if gamma is not None:
            assert differ > 0, "a tiny gamma must make the competitive rule drop some rival-approved objects"
    finally:
        g.gamma = saved_gamma
    with pytest.raises(ValueError):
        NeuralBackend(g, backend.features, filter_rule="nope")


def test_rival_towers_are_computed_once_per_concept_and_objects_once_per_scene(setup, monkeypatch):
    """The competitive filter's rival concepts are projected once per (attribute, concept) for the backend's
    life, the objects and each argument once per scene: the filters give what a fresh backend per scene gives."""
    backend, cache, _, _ = setup
    g = backend.g
    shared = NeuralBackend(g, backend.features)
    vis = g.visual["color"]
    calls = {"concepts": 0, "objects": 0}
    concepts, objects = vis.embed_concepts, vis.embed_objects

    def count(name, fn):
        def wrapped(x):
            calls[name] += 1
            return fn(x)
        return wrapped

    monkeypatch.setattr(vis, "embed_concepts", count("concepts", concepts))
    monkeypatch.setattr(vis, "embed_objects", count("objects", objects))
    sids = list(cache.scenes)[:3]
    for sid in sids:
        scene = detection_scene(cache[sid])
        every = np.ones(len(scene), dtype=bool)
        gr = shared.bind(scene)
        for _ in range(2):
            for value in ("red", "blue"):
                got = gr.filter("color", every, value)
                assert np.array_equal(got, NeuralBackend(g, backend.features).bind(scene).filter("color", every, value))
    towers = [k for k in shared._rival_towers if k[0] == "color"]
    assert len(towers) == 2  # red and blue, whatever the scene
    # the shared backend: 2 rival towers + per scene 1 object pass + 2 argument projections;
    # each fresh backend above costs its own object pass, argument projection and rival tower on top
    n_fresh = len(sids) * 2 * 2
    assert calls["objects"] == len(sids) + n_fresh
    assert calls["concepts"] == 2 + len(sids) * 2 + n_fresh * 2


def test_programs_on_one_scene_share_its_scores_until_the_memory_changes(setup, monkeypatch):
    """A scene's object embeddings, similarities and relation logits are computed by its first program and
    reused by the next ones (same answers as a fresh backend); a query's own embeddings are not shared, and a
    change of the concept memory starts the scene afresh."""
    from nsman.dsl.program import parse_program

    backend, cache, _, _ = setup
    g = backend.g
    shared = NeuralBackend(g, backend.features)
    calls = {"objects": 0, "relation": 0}
    objects, relation = g.visual["color"].embed_objects, g.relation.forward

    def counted(name, fn):
        def wrapped(*a, **kw):
            calls[name] += 1
            return fn(*a, **kw)
        return wrapped

    monkeypatch.setattr(g.visual["color"], "embed_objects", counted("objects", objects))
    monkeypatch.setattr(g.relation, "forward", counted("relation", relation))
    sid = next(iter(cache.scenes))
    scene = detection_scene(cache[sid])
    progs = ["scene filter_color[red] count", "scene filter_color[red] filter_color[blue] count",
             "scene filter_color[blue] unique relate[left] count", "scene filter_color[red] unique relate[left] count"]
    for text in progs * 2:
        prog = parse_program(text)
        got = execute(prog, scene, shared).answer
        fresh = NeuralBackend(g, backend.features)
        before = dict(calls)
        assert got == execute(prog, scene, fresh).answer
        calls.update(before)  # count the shared backend's passes only
    assert calls == {"objects": 1, "relation": 1}
    sc = shared.scene_scores(cache[sid])
    assert set(sc.sims["color"]) == {"red", "blue"} and set(sc.rel_logits) == {"R:left"}
    own = shared.bind(scene, parse_program("scene filter_color[reddish] count"),
                      embeddings={"reddish": backend.memory.embed_word(("color",), "red")})
    assert "reddish" in own.sims["color"] and "reddish" not in sc.sims["color"]
    version = backend.memory.version
    backend.memory.version += 1  # as ConceptMemory.add does
    try:
        assert shared.scene_scores(cache[sid]) is not sc and not shared.scene_scores(cache[sid]).sims["color"]
    finally:
        backend.memory.version = version


def test_checkpoint_without_compatibility_table_falls_back_to_the_margin_rule(setup):
    backend, cache, _, _ = setup
    g = backend.g
    saved = g.concept_compat
    try:
        g.concept_compat = {}
        sid = next(iter(cache.scenes))
        scene = detection_scene(cache[sid])
        every = np.ones(len(scene), dtype=bool)
        a = NeuralBackend(g, backend.features).bind(scene).filter("color", every, "red")
        b = NeuralBackend(g, backend.features, filter_rule="margin").bind(scene).filter("color", every, "red")
        assert np.array_equal(a, b)
    finally:
        g.concept_compat = saved


def test_relax_unique_takes_near_misses_and_clear_leaders_only():
    from types import SimpleNamespace

    import numpy as np

    from nsman.models.neural_backend import NeuralGrounding

    g = NeuralGrounding.__new__(NeuralGrounding)
    g.b = SimpleNamespace(relax_unique=True, relax_empty=0.5, relax_lead=0.02)
    inp = np.array([True, True, True, False])
    g._trail = []
    empty = g._record(inp, np.array([-0.3, -0.1, -0.9, 0.5]))  # nobody passes; object 3 is not in the input
    assert not empty.any()
    assert g.relax_unique(empty) == 1  # the best member of the input, 0.1 below the threshold
    g._trail = []
    far = g._record(inp, np.array([-0.7, -0.6, -0.9, 0.5]))
    assert g.relax_unique(far) is None  # a clear miss stays a failure ("no such object")
    g._trail = []
    two = g._record(inp, np.array([0.30, 0.05, -0.2, 0.0]))
    assert two.tolist() == [True, True, False, False] and g.relax_unique(two) == 0  # leads by 0.25
    g._trail = []
    tie = g._record(inp, np.array([0.30, 0.29, -0.2, 0.0]))
    assert g.relax_unique(tie) is None  # two equally good objects: still ambiguous
    assert g.relax_unique(np.array([False, False, False, True])) is None  # not a recorded step's output
    g.b.relax_unique = False
    assert g.relax_unique(empty) is None


def test_executor_unique_uses_the_backends_relaxation():
    import numpy as np

    from nsman.dsl.executor import Context, _unique

    class G:
        n = 3

        def relax_unique(self, mask):
            return 2 if not mask.any() else None

    ctx = Context.__new__(Context)
    ctx.g, ctx.ids, ctx.descs = G(), np.arange(3), ["red mug"]
    assert _unique(ctx, None, np.zeros(3, dtype=bool)) == 2
    assert "nearest miss 2" in ctx.note  # the trace says how unique decided
    import pytest

    from nsman.dsl.executor import StepFailure

    with pytest.raises(StepFailure, match="2 objects match 'red mug'"):
        _unique(ctx, None, np.array([True, True, False]))
