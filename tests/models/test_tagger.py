"""The concept tagger's module-level pieces: length-sorted batched prediction (input order kept),
bf16 autocast, word-level augmentation (same-tag training phrases, valid IOB), the fused optimiser
and the warm-up / linear-decay schedule."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch

from nsman.models.components.tags import TAGS, spans_of
from nsman.models.lit_tagger import LitTagger

WORDS = [
    ["how", "many", "red", "things", "are", "to", "the", "left", "of", "the", "soda", "drink", "?"],
    [],
    ["pick", "up", "the", "mug", "."],
    ["is", "the", "leftmost", "plastic", "object", "closer", "to", "the", "fork", "than", "the", "blue", "cup", "?"],
    ["where", "is", "the", "apple", "?"],
]


@pytest.fixture(scope="module")
def tagger() -> LitTagger:
    torch.manual_seed(0)
    return LitTagger(arch="transformer", text_model="minilm", precision="32").eval()


def test_predict_tags_keeps_input_order(tagger):
    one_by_one = [tagger.predict_tags([w])[0] for w in WORDS]
    batched = tagger.predict_tags(WORDS, batch_size=2)  # sorted by length across chunks, then put back
    assert batched == one_by_one
    assert [len(t) for t in batched] == [len(w) for w in WORDS] and batched[1] == []
    assert all(t in TAGS for row in batched for t in row)


def test_bf16_autocast_predicts(tagger):
    tagger.hparams.precision = "bf16"
    try:
        with tagger._autocast():
            logits, _ = tagger.net([WORDS[0]])
        assert logits.dtype == torch.bfloat16
        assert [len(t) for t in tagger.predict_tags(WORDS)] == [len(w) for w in WORDS]
    finally:
        tagger.hparams.precision = "32"
    with tagger._autocast():
        assert tagger.net([WORDS[0]])[0].dtype == torch.float32


def test_augment_swaps_same_tag_training_phrases():
    m = LitTagger(arch="gru", augment=1.0, seed=3)
    m._phrases = {"CAT": [("soda", "drink"), ("mug",)], "COL": [("green",)], "REL": [("behind",)]}
    rec = {"words": WORDS[3], "tags": ["O", "O", "B-LOC", "B-MAT", "O", "B-HREL", "I-HREL", "O", "B-CAT", "O",
                                       "O", "B-COL", "B-CAT", "O"]}
    swapped = 0
    for _ in range(20):
        words, tags = m._augment(rec)
        assert len(words) == len(tags)
        spans = spans_of(tags)
        assert [t for *_, t in spans] == ["LOC", "MAT", "HREL", "CAT", "COL", "CAT"]  # same tags, same order
        for s, e, t in spans:
            phrase = tuple(words[s:e])
            assert phrase in m._phrases.get(t, []) or phrase == tuple(rec["words"][s:e])
            assert tags[s] == f"B-{t}" and all(x == f"I-{t}" for x in tags[s + 1:e])
        swapped += words != rec["words"]
    assert swapped == 20  # augment=1.0 swaps every phrase with a pool (CAT, COL)
    assert rec["words"] == WORDS[3]  # the record is not mutated
    m.hparams.augment = 0.0
    assert m._augment(rec) == (rec["words"], rec["tags"])


def test_fused_optimizer_and_linear_schedule():
    m = LitTagger(arch="gru", lr_schedule="linear", warmup=0.25)
    m._trainer = SimpleNamespace(estimated_stepping_batches=8)
    cfg = m.configure_optimizers()
    opt, sched = cfg["optimizer"], cfg["lr_scheduler"]["scheduler"]
    assert opt.defaults["fused"] is True and cfg["lr_scheduler"]["interval"] == "step"
    lrs = []
    for _ in range(8):
        lrs.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert lrs[0] == pytest.approx(3e-3 / 2) and lrs[1] == pytest.approx(3e-3)  # warm-up over 2 steps
    assert lrs[2:] == sorted(lrs[2:], reverse=True) and lrs[-1] < 3e-3 / 4  # then decays towards 0
    assert not isinstance(LitTagger(arch="gru").configure_optimizers(), dict)


def test_decode_gives_the_best_well_formed_iob_sequence():
    from nsman.models.components.tagger import decode

    idx = {t: i for i, t in enumerate(TAGS)}

    def logits(rows):
        out = torch.full((len(rows), len(TAGS)), -5.0)
        for i, prefs in enumerate(rows):
            for t, v in prefs.items():
                out[i, idx[t]] = v
        return out

    # "plastic cup": argmax would give B-MAT I-CAT (I-CAT cannot follow a MAT span)
    a = logits([{"O": 3.0}, {"B-MAT": 3.0}, {"I-CAT": 2.0, "B-CAT": 1.5}])
    # "to the right of": a span continues; an I- tag cannot open the query
    b = logits([{"I-REL": 2.0, "B-REL": 1.0}, {"I-REL": 3.0}, {"I-REL": 3.0}])
    batch = torch.stack([a, b])
    valid = torch.ones(2, 3, dtype=torch.bool)
    assert decode(batch, valid, [3, 3]) == [["O", "B-MAT", "B-CAT"], ["B-REL", "I-REL", "I-REL"]]
    # padding past a query's end and truncated (invalid) words
    valid[1, 2] = False
    out = decode(batch, valid, [3, 2])
    assert out[1] == ["B-REL", "I-REL"] and out[0] == ["O", "B-MAT", "B-CAT"]
    invalid = torch.tensor([[True, True, False]])
    assert decode(a[None], invalid, [3]) == [["O", "B-MAT", "O"]]
    for tags in decode(torch.randn(4, 7, len(TAGS)), torch.ones(4, 7, dtype=torch.bool), [7, 5, 1, 0]):
        assert all(not t.startswith("I-") or (p != "O" and p[2:] == t[2:]) for p, t in zip(["O", *tags], tags))


def test_bad_options_raise():
    with pytest.raises(ValueError, match="precision"):
        LitTagger(arch="gru", precision="fp8")
    with pytest.raises(ValueError, match="lr_schedule"):
        LitTagger(arch="gru", lr_schedule="cosine")


def _logits(rows):
    idx = {t: i for i, t in enumerate(TAGS)}
    out = torch.full((len(rows), len(TAGS)), -5.0)
    for i, prefs in enumerate(rows):
        for t, v in prefs.items():
            out[i, idx[t]] = v
    return out


def test_decode_forbids_two_adjacent_phrases_of_one_type():
    from nsman.models.components.tagger import decode

    # "hot spicy pringles": each word prefers to open a category of its own
    a = _logits([{"B-CAT": 3.0, "I-CAT": 1.0}, {"B-CAT": 3.0, "I-CAT": 2.0}, {"B-CAT": 3.0, "I-CAT": 2.5}])
    valid = torch.ones(1, 3, dtype=torch.bool)
    assert decode(a[None], valid, [3], forbid_repeat=False) == [["B-CAT", "B-CAT", "B-CAT"]]
    assert decode(a[None], valid, [3]) == [["B-CAT", "I-CAT", "I-CAT"]]
    # "cyan mug": a colour may precede a category; two categories may not sit side by side
    b = _logits([{"B-CAT": 3.0, "B-COL": 2.0}, {"B-CAT": 4.0}])
    assert decode(b[None], torch.ones(1, 2, dtype=torch.bool), [2]) == [["B-COL", "B-CAT"]]
    for tags in decode(torch.randn(4, 7, len(TAGS)), torch.ones(4, 7, dtype=torch.bool), [7, 5, 1, 0]):
        spans = spans_of(tags)
        assert all(not (e1 == s2 and t1 == t2) for (_, e1, t1), (s2, _, t2) in zip(spans, spans[1:]))


def test_type_bonus_moves_the_type_not_the_concept_mass():
    from nsman.models.components.tagger import decode
    from nsman.models.components.tags import CONCEPT_TAGS

    # "the cyan object": the tagger says category; the meaning prior says colour
    x = _logits([{"O": 4.0}, {"B-CAT": 3.0, "B-COL": 1.0, "O": 0.0}, {"O": 4.0}])
    bonus = torch.zeros(1, 3, len(CONCEPT_TAGS))
    valid = torch.ones(1, 3, dtype=torch.bool)
    assert decode(x[None], valid, [3], bonus) == [["O", "B-CAT", "O"]]
    bonus[0, 1, CONCEPT_TAGS.index("COL")] = 5.0
    assert decode(x[None], valid, [3], bonus) == [["O", "B-COL", "O"]]
    # a word the tagger calls O stays O, however strong the bonus of a type
    bonus[0, 0, CONCEPT_TAGS.index("CAT")] = 50.0
    assert decode(x[None], valid, [3], bonus)[0][0] == "O"


def _hashing_prior(words):
    from nsman.models.components.concept_memory import hashing_embedder
    from nsman.models.components.concept_types import ConceptTypePrior

    background = ["house", "river", "walk", "green", "number", "again", "water", "table", "paper", "music"]
    return ConceptTypePrior(words, ("hashing",), background, embedders={"hashing": (hashing_embedder, lambda p: True)})


def test_concept_type_prior_types_words_by_their_nearest_training_words():
    prior = _hashing_prior({"COL": ["blue", "purple"], "MAT": ["metal", "ceramic"], "CAT": ["mug", "soda drink", "laptop"]})
    assert prior.best("bluish") == "COL" and prior.best("metallic") == "MAT" and prior.best("laptops") == "CAT"
    z = prior.z(["bluish", "metallic"])
    assert z.shape == (2, 6) and torch.isinf(z[:, 3:]).all()  # REL, LOC, HREL have no training word here
    with pytest.raises(ValueError, match="unknown concept tag"):
        _hashing_prior({"SIZE": ["big"]})


def test_colour_lexicon_adds_colour_evidence_for_colour_names_only():
    from nsman.models.components.concept_memory import hashing_embedder
    from nsman.models.components.concept_types import ConceptTypePrior
    from nsman.models.components.tags import CONCEPT_TAGS

    words = {"COL": ["blue", "purple"], "MAT": ["metal", "ceramic"], "CAT": ["mug", "laptop"]}
    background = ["house", "river", "walk", "green", "number", "again", "water", "table", "paper", "music"]
    emb = {"hashing": (hashing_embedder, lambda p: True)}
    plain = ConceptTypePrior(words, ("hashing",), background, embedders=emb)
    lex = ConceptTypePrior(words, ("hashing",), background, embedders=emb, colour_lexicon=3.0)
    col = CONCEPT_TAGS.index("COL")
    diff = lex.z(["cyan", "magenta", "zebra", "quartz"]) - plain.z(["cyan", "magenta", "zebra", "quartz"])
    assert torch.allclose(diff[:2, col], torch.tensor([3.0, 3.0]))  # XKCD colour names
    diff[:2, col] = 0.0
    assert torch.nan_to_num(diff, posinf=0.0, neginf=0.0).abs().sum() == 0  # nothing else moves


def test_type_bonus_only_for_words_outside_the_training_questions():
    from nsman.models.components.tags import CONCEPT_TAGS

    words = {"COL": ["blue", "purple"], "MAT": ["metal", "ceramic"], "CAT": ["mug", "laptop"]}
    m = LitTagger(arch="gru", type_words=words, seen_words=["the", "is", "object", "blue", "?"], type_weight=2.0)
    m._prior = _hashing_prior(words)
    bonus = m.type_bonus([["the", "bluish", "object", "?"], ["is", "blue", "?", "?"]])
    assert bonus.shape == (2, 4, len(CONCEPT_TAGS))
    assert bonus[0, 1].abs().sum() > 0 and int(bonus[0, 1].argmax()) == CONCEPT_TAGS.index("COL")
    assert bonus[0, [0, 2, 3]].abs().sum() == 0 and bonus[1].abs().sum() == 0  # seen words and punctuation: none
    assert torch.equal(2.0 * m._prior.z(["bluish"])[0][:3], bonus[0, 1][:3])
    assert LitTagger(arch="gru", type_prior=False).type_bonus([["the", "bluish"]]) is None
    assert LitTagger(arch="gru").type_bonus([["the", "bluish"]]) is None  # a checkpoint from before the prior


def test_augment_unseen_puts_a_random_word_in_open_class_phrases():
    m = LitTagger(arch="gru", augment_unseen=1.0, seed=0)
    m._random_words = ["zebra", "quartz", "violin"]
    rec = {"words": WORDS[3], "tags": ["O", "O", "B-LOC", "B-MAT", "O", "B-HREL", "I-HREL", "O", "B-CAT", "O",
                                       "O", "B-COL", "B-CAT", "O"]}
    words, tags = m._augment(rec)
    assert tags == ["O", "O", "B-LOC", "B-MAT", "O", "B-HREL", "I-HREL", "O", "B-CAT", "O", "O", "B-COL", "B-CAT", "O"]
    assert [words[i] for i in (2, 3, 8, 11, 12)] == [w for w in words if w in m._random_words]
    assert words[5:7] == ["closer", "to"]  # relations are closed-class: kept


def test_augment_unseen_o_puts_random_words_outside_the_phrases_tagged_o():
    m = LitTagger(arch="gru", augment_unseen_o=1.0, seed=0)
    m._random_words = ["zebra", "quartz", "violin"]
    tags = ["O", "O", "B-LOC", "B-MAT", "O", "B-HREL", "I-HREL", "O", "B-CAT", "O", "O", "B-COL", "B-CAT", "O"]
    words, out = m._augment({"words": WORDS[3], "tags": tags})
    assert out == tags  # the tags do not change: a random word outside a phrase is O
    for i, (w, t) in enumerate(zip(WORDS[3], tags)):
        if t == "O" and w.isalpha():
            assert words[i] in m._random_words
        else:  # phrases and punctuation are kept
            assert words[i] == w
    m0 = LitTagger(arch="gru", seed=0)  # off by default in the module (the config turns it on)
    assert m0._augment({"words": WORDS[3], "tags": tags}) == (WORDS[3], tags)


def test_augment_unseen_part_keeps_one_word_of_a_multi_word_phrase():
    m = LitTagger(arch="gru", augment_unseen_part=1.0, seed=0)
    m._random_words = ["zebra", "quartz", "violin"]
    words = ["how", "many", "soda", "drink", "are", "left", "of", "the", "red", "cup", "?"]
    tags = ["O", "O", "B-CAT", "I-CAT", "O", "B-REL", "I-REL", "O", "B-COL", "B-CAT", "O"]
    out, out_tags = m._augment({"words": words, "tags": tags})
    assert out_tags == tags
    assert sum(w in m._random_words for w in out[2:4]) == 1 and {"soda", "drink"} & set(out[2:4])
    assert out[:2] + out[4:] == words[:2] + words[4:]  # one-word phrases, relations and O words are kept


def test_augment_compound_extends_category_phrases_into_compound_names():
    m = LitTagger(arch="gru", augment_compound=1.0, seed=0)
    m._random_words = ["zebra", "quartz", "violin"]
    m._compound_words = ["zebra", "quartz"]  # the pool without colour-lexicon words
    words = ["how", "many", "soda", "drink", "are", "left", "of", "the", "red", "cup", "?"]
    tags = ["O", "O", "B-CAT", "I-CAT", "O", "B-REL", "I-REL", "O", "B-COL", "B-CAT", "O"]
    shapes = set()
    for _ in range(40):
        out, out_tags = m._augment({"words": words, "tags": tags})
        assert len(out) == len(out_tags)
        spans = spans_of(out_tags)
        assert [t for _, _, t in spans] == ["CAT", "REL", "COL", "CAT"]  # same phrases, same order
        (s1, e1, _), _, (s3, e3, _), (s4, e4, _) = spans
        first, last = out[s1:e1], out[s4:e4]
        for phrase, core in ((first, ["soda", "drink"]), (last, ["cup"])):
            k = next(i for i in range(len(phrase)) if phrase[i:i + len(core)] == core)
            extra = phrase[:k] + phrase[k + len(core):]
            assert 1 <= len(extra) <= 2 and set(extra) <= {"zebra", "quartz"}
            shapes.add(("before" if k else "after", len(extra)))
        assert out[s3:e3] == ["red"] and out[:2] == ["how", "many"]  # colours, relations and O words are kept
    assert shapes == {("before", 1), ("before", 2), ("after", 1)}
    assert LitTagger(arch="gru", seed=0)._augment({"words": words, "tags": tags}) == (words, tags)  # off by default


def test_compound_pool_leaves_out_colour_names():
    m = LitTagger(arch="gru", seed=0)
    m._random_words = ["zebra", "cyan", "quartz", "magenta"]
    assert m._compound_pool() == ["zebra", "quartz"]


def _compound_case(words: str, tags: str, unseen: tuple[str, ...], z: dict[str, dict[str, float]] | None = None):
    """(words, tags, z [W, 6], unseen flags) for :func:`join_compounds`; ``z`` by word and type (default 0)."""
    from nsman.models.components.tags import CONCEPT_TAGS

    w, t = words.split(), tags.split()
    assert len(w) == len(t)
    zt = torch.zeros(len(w), len(CONCEPT_TAGS))
    for i, word in enumerate(w):
        for kind, v in (z or {}).get(word, {}).items():
            zt[i, CONCEPT_TAGS.index(kind)] = v
    return w, t, zt, [x in unseen for x in w]


@pytest.mark.parametrize("words, tags, unseen, z, want", [
    # an unseen modifier typed as an attribute without the prior's backing joins the name after it
    ("the tall cup ?", "O B-COL B-CAT O", ("tall",), {"tall": {"COL": 1.7}}, "O B-CAT I-CAT O"),
    ("the hexagonal cup .", "O B-MAT B-CAT O", ("hexagonal",), {}, "O B-CAT I-CAT O"),
    ("the tall cup ?", "O B-LOC B-CAT O", ("tall",), {"tall": {"LOC": 1.8}}, "O B-CAT I-CAT O"),
    # ... but a colour the prior knows stays a colour, and seen words never move
    ("the cyan cup ?", "O B-COL B-CAT O", ("cyan",), {"cyan": {"COL": 3.7}}, "O B-COL B-CAT O"),
    ("the red cup ?", "O B-COL B-CAT O", (), {}, "O B-COL B-CAT O"),
    # an O word after a determiner, leaning to the object types
    ("the sherlock holmes book ?", "O O B-CAT I-CAT O", ("sherlock", "holmes"), {"sherlock": {"CAT": 0.7, "REL": -6, "LOC": -4, "HREL": -5}},
     "O B-CAT I-CAT I-CAT O"),
    # the head noun after a category: an attribute the prior does not back, or an O noun before the phrase's end
    ("the juice package that", "O B-CAT B-MAT O", ("package",), {"package": {"MAT": 2.1}}, "O B-CAT I-CAT O"),
    ("the soda product ?", "O B-CAT O O", ("product",), {"product": {"CAT": 3.2, "MAT": 3.8, "REL": 0.6}},
     "O B-CAT I-CAT O"),
    ("is the mug metallic ?", "O O B-CAT B-MAT O", ("metallic",), {"metallic": {"MAT": 10.2}}, "O O B-CAT B-MAT O"),
    # an attribute between two category phrases is part of one name, whatever the prior says
    ("the sour cream pringles .", "O B-CAT B-COL B-CAT O", ("sour", "cream"), {"cream": {"COL": 6.5}},
     "O B-CAT I-CAT I-CAT O"),
    ("the sour cream pringles .", "O B-COL B-CAT I-CAT O", ("sour", "cream"), {"sour": {"COL": 1.3}},
     "O B-CAT I-CAT I-CAT O"),
    # an ampersand inside a name joins its conjuncts, whatever their type
    ("the hot & spicy pringles ?", "O B-COL O O B-CAT O", ("hot", "spicy"),
     {"hot": {"COL": 3.1}, "spicy": {"CAT": 3.4, "REL": -3.9, "LOC": -2.9, "HREL": -3.7}}, "O B-CAT I-CAT I-CAT I-CAT O"),
    ("the red & spicy pringles ?", "O B-COL O B-CAT I-CAT O", ("spicy",), {}, "O B-COL O B-CAT I-CAT O"),
    # adverbs / verbs after a noun lean to the spatial types: they stay O
    ("is there a banana anywhere ?", "O O O B-CAT O O", ("anywhere",), {"anywhere": {"REL": 3.1}}, "O O O B-CAT O O"),
    ("put the mugs away .", "O O B-CAT O O", ("away",), {"away": {"CAT": 1.0, "REL": 5.4}}, "O O B-CAT O O"),
    # an O noun followed by a preposition is no head: "do the mug and the bowl match in colour"
    ("the bowl match in colour", "O B-CAT O O O", ("match",), {"match": {"CAT": 3.7}}, "O B-CAT O O O"),
])
def test_join_compounds(words, tags, unseen, z, want):
    from nsman.models.components.tagger import join_compounds

    w, t, zt, un = _compound_case(words, tags, unseen, z)
    assert join_compounds(w, t, zt, un, gate=3.0) == want.split()


def test_a_colour_named_after_a_thing_and_the_noun_can_join_the_name():
    from nsman.domain.colour_names import colour_rgb
    from nsman.models.components.tagger import join_compounds

    assert colour_rgb("cranberry") is not None and colour_rgb("magenta") is not None
    # the lexicon's 3 z lift cranberry to colour (4.2); without it the prior puts it nearer a category (3.3 > 1.2)
    w, t, z, un = _compound_case("the cranberry juice ?", "O B-COL B-CAT O", ("cranberry",),
                                 {"cranberry": {"CAT": 3.3, "COL": 4.2}})
    assert join_compounds(w, t, z, un, gate=3.0, colour_bonus=3.0) == "O B-CAT I-CAT O".split()
    assert join_compounds(w, t, z, un, gate=3.0) == t  # the prior's 4.2 taken as it is: a colour
    w, t, z, un = _compound_case("the magenta cup ?", "O B-COL B-CAT O", ("magenta",),
                                 {"magenta": {"CAT": 0.9, "COL": 7.6}})
    assert join_compounds(w, t, z, un, gate=3.0, colour_bonus=3.0) == t  # a colour word: stays
    # "can": a modal verb in the templates, the head of "soda can" at a noun phrase's end
    for text, tags, want in [("is there a soda can ?", "O O O B-CAT O O", "O O O B-CAT I-CAT O"),
                             ("the soda cans left of the mug", "O B-CAT O B-REL I-REL O B-CAT",
                              "O B-CAT I-CAT B-REL I-REL O B-CAT"),
                             ("how many mugs can you see ?", "O O B-CAT O O O O", "O O B-CAT O O O O")]:
        w, t, z, un = _compound_case(text, tags, (), {})
        assert join_compounds(w, t, z, un, gate=3.0) == want.split(), text


def test_compound_gate_zero_and_seen_words_keep_the_viterbi_tags():
    from nsman.models.components.tagger import join_compounds

    w, t, zt, un = _compound_case("the tall cup ?", "O B-COL B-CAT O", (), {})
    assert join_compounds(w, t, zt, un, gate=3.0) == t  # nothing unseen: never moved
    m = LitTagger(arch="gru", type_words={"COL": ["blue"], "CAT": ["cup"]}, seen_words=["the", "cup", "?"],
                  compound_gate=0.0, type_weight=0.0)
    m.eval()
    logits = torch.full((1, 4, len(TAGS)), -5.0)
    for i, tag in enumerate(t):
        logits[0, i, TAGS.index(tag)] = 5.0

    class FixedNet(torch.nn.Module):  # the tagger's scores: the Viterbi path is t
        def forward(self, words):
            return logits, torch.ones(1, 4, dtype=torch.bool)

    m.net = FixedNet()
    _, _, z, _ = _compound_case("the tall cup ?", "O B-COL B-CAT O", (), {"tall": {"COL": 1.7}})
    m._prior_z = lambda words: (z[None], torch.tensor([[False, True, False, False]]))
    assert m.predict_tags([w]) == [t]  # gate 0: the Viterbi's tags
    m.hparams.compound_gate = 3.0
    assert m.predict_tags([w]) == [["O", "B-CAT", "I-CAT", "O"]]


def test_lexicon_mask_keeps_one_word_concept_words_to_their_types_and_pro_forms_o():
    from nsman.models.components.tagger import decode, lexicon_mask, word_types

    type_words = {"CAT": ["mug", "orange", "juice box"], "COL": ["orange", "blue"], "MAT": ["glass"],
                  "LOC": ["closest"], "REL": ["closer to"]}
    words = [["the", "closest", "glass", "mug", "one", "box", "orange"]]
    types = word_types(type_words)
    mask = lexicon_mask(words, types, 8)
    assert mask.shape == (1, 8, len(TAGS))
    allowed = {w: {t for t, ok in zip(TAGS, mask[0, i].tolist()) if ok} for i, w in enumerate(words[0])}
    assert allowed["closest"] == {"O", "B-LOC", "I-LOC"}
    assert allowed["glass"] == {"O", "B-MAT", "I-MAT"}
    assert allowed["one"] == {"O"}
    assert allowed["orange"] == {"O", "B-CAT", "I-CAT", "B-COL", "I-COL"}
    assert allowed["the"] == allowed["box"] == set(TAGS)  # no one-word concept word ("juice box" is two)
    assert lexicon_mask([["the", "red", "cup"]], types, 3) is None
    # decoding: the tagger's best tag for "closest" is REL and for "one" CAT; the mask leaves LOC and O
    logits = torch.full((1, 8, len(TAGS)), -4.0)
    for i, tag in enumerate(["O", "B-REL", "B-CAT", "B-CAT", "B-CAT", "O", "B-COL", "O"]):
        logits[0, i, TAGS.index(tag)] = 4.0
    logits[0, 1, TAGS.index("B-LOC")] = 1.0
    logits[0, 2, TAGS.index("O")] = logits[0, 4, TAGS.index("O")] = 0.0  # the best allowed tags: O
    valid = torch.ones(1, 8, dtype=torch.bool)
    plain = decode(logits, valid, [7], forbid_repeat=False)[0]
    assert plain[1] == "B-REL" and plain[4] == "B-CAT"
    masked = decode(logits, valid, [7], forbid_repeat=False, allowed=mask)[0]
    assert masked[1] == "B-LOC" and masked[2] == "O" and masked[4] == "O" and masked[6] == "B-COL"


def test_lexicon_mask_keeps_the_workspace_and_the_viewpoint_o_unless_the_vocabulary_names_them():
    from nsman.models.components.tagger import lexicon_mask, word_types

    words = [["does", "the", "table", "hold", "mugs", "closest", "to", "the", "camera"]]
    mask = lexicon_mask(words, word_types({"CAT": ["mug"]}), 9)
    assert mask[0, 2].tolist() == [t == "O" for t in TAGS] and mask[0, 8].tolist() == [t == "O" for t in TAGS]
    assert mask[0, 3].all()  # "hold": any tag
    named = lexicon_mask(words, word_types({"CAT": ["table"]}), 9)  # a vocabulary with a table object
    assert {t for t, ok in zip(TAGS, named[0, 2].tolist()) if ok} == {"O", "B-CAT", "I-CAT"}


def test_hyper_mask_needs_a_free_than_after_a_hyper_relation():
    from nsman.models.components.tagger import hyper_mask

    hrel = [i for i, t in enumerate(TAGS) if t.endswith("-HREL")]
    words = [["things", "closer", "to", "the", "mug", "than", "the", "cup", "?"],   # HREL possible before "than"
             ["things", "closer", "to", "the", "mug", "smaller", "than", "the", "cup"],  # "smaller than": no free than
             ["things", "closer", "to", "the", "mug", "?"]]
    mask = hyper_mask(words, {"smaller", "bigger"}, 9)
    assert mask[0, :5][:, hrel].all() and not mask[0, 6:][:, hrel].any()
    assert not mask[1][:, hrel].any() and not mask[2, :6][:, hrel].any()  # (past a query's end: padding)
    assert mask[..., [i for i in range(len(TAGS)) if i not in hrel]].all()  # only the hyper-relation tags are masked
    assert hyper_mask([["than", "x"]], set(), 2)[0, 0, hrel].all()  # the free "than" itself is the last one allowed


def test_trim_articles_ends_no_phrase_in_an_article():
    from nsman.models.components.tagger import trim_articles

    words = "is anything behind the mug or on the right side of the bowl ?".split()
    tags = "O O B-REL I-REL B-CAT O B-REL I-REL I-REL I-REL I-REL I-REL B-CAT O".split()
    assert trim_articles(words, tags) == "O O B-REL O B-CAT O B-REL I-REL I-REL I-REL I-REL O B-CAT O".split()
    inner = "O O B-REL I-REL I-REL I-REL O O O O O O O O".split()  # "behind the mug or": no article at its end
    assert trim_articles(words, inner) == inner
    assert trim_articles(["the"], ["B-CAT"]) == ["B-CAT"]  # a one-word phrase is left as it is


def test_a_relation_with_nothing_after_it_in_its_clause_is_a_location():
    from nsman.models.components.tagger import anchor_relations

    words = "lift the cup on the far left .".split()
    assert anchor_relations(words, "O O B-CAT B-REL I-REL I-REL I-REL O".split()) == \
        "O O B-CAT B-LOC I-LOC I-LOC I-LOC O".split()
    words = "the red object on the left , what is it ?".split()
    tags = "O B-COL O B-REL I-REL I-REL O O O O O".split()
    assert anchor_relations(words, tags)[3:6] == ["B-LOC", "I-LOC", "I-LOC"]
    words = "grab the mug that is furthest right".split()  # no punctuation: the end of the query ends the clause
    assert anchor_relations(words, "O O B-CAT O O B-LOC B-REL".split())[5:] == ["B-LOC", "I-LOC"]  # joins the location
    assert anchor_relations("lift the cup to the left of the mug .".split(), "O O B-CAT B-REL I-REL I-REL I-REL O B-CAT O".split()) \
        == "O O B-CAT B-REL I-REL I-REL I-REL O B-CAT O".split()
    assert anchor_relations("are more things left of it than right of it ?".split(),
                            "O O O B-REL I-REL O O B-REL I-REL O O".split()) == "O O O B-REL I-REL O O B-REL I-REL O O".split()
    its = "the thing to its right ?".split()  # the pronoun is the anchor
    assert anchor_relations(its, "O O O O B-REL O".split()) == "O O O O B-REL O".split()


def test_a_relation_needs_a_spatial_word():
    from nsman.models.components.tagger import anchor_relations, relation_heads

    heads = relation_heads({"REL": ["to the left of", "behind", "closer to"], "HREL": ["closer to"]})
    assert heads == {"left", "behind", "closer"}
    words = "point to the leftmost object .".split()
    seen = frozenset(words) | {"left"}
    assert anchor_relations(words, "O B-REL O B-LOC O O".split(), heads, seen) == "O O O B-LOC O O".split()
    near = "the cup near the mug".split()  # a user's own relation word (unseen) may be one
    assert anchor_relations(near, "O B-CAT B-REL O B-CAT".split(), heads, frozenset({"the", "cup", "mug"})) \
        == "O B-CAT B-REL O B-CAT".split()
    left = "the cup to the left of the mug".split()
    tags = "O B-CAT B-REL I-REL I-REL I-REL O B-CAT".split()
    assert anchor_relations(left, tags, heads, frozenset(left)) == tags


def test_viterbi_tables_are_built_once_per_forbid_repeat_and_never_written():
    """decode's transition / start tables are kept per ``forbid_repeat`` (each setting its own, whichever
    ran first) and decoding leaves them as built."""
    from nsman.models.components import tagger as tg

    a = _logits([{"B-CAT": 3.0, "I-CAT": 1.0}, {"B-CAT": 3.0, "I-CAT": 2.0}])
    valid = torch.ones(1, 2, dtype=torch.bool)
    tg._viterbi_tables.cache_clear()
    for _ in range(2):
        assert tg.decode(a[None], valid, [2]) == [["B-CAT", "I-CAT"]]
        assert tg.decode(a[None], valid, [2], forbid_repeat=False) == [["B-CAT", "B-CAT"]]
    for repeat in (True, False):
        trans, start, only_o = tg._viterbi_tables(repeat)
        ok = tg.iob_transitions() & ~tg.repeat_transitions() if repeat else tg.iob_transitions()
        assert torch.equal(trans, torch.where(ok, 0.0, float("-inf")))
        assert torch.equal(torch.isinf(start), torch.tensor([t.startswith("I-") for t in TAGS]))
        assert only_o[0] == 0 and bool(torch.isinf(only_o[1:]).all())
