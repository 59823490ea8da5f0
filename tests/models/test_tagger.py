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
