"""Offline text models: MiniLM phrase embeddings, GloVe, and distilBERT's clear offline error."""

import pytest
import torch

from nsman.models.components.text_models import (
    DISTILBERT,
    TextModelError,
    embed_phrases,
    load_glove,
    load_tokenizer,
    phrase_embedder,
    sentence_embedder,
)


def test_minilm_phrase_embeddings_are_cached_and_context_free():
    torch.set_num_threads(1)
    e = embed_phrases(["red", "to the left of", "Red", "metal", "metallic"])
    assert e.shape == (5, 384) and e.dtype == torch.float32
    assert torch.allclose(e[0], e[2])  # case and spacing are normalised
    cos = torch.nn.functional.cosine_similarity
    assert cos(e[3], e[4], dim=0) > cos(e[3], e[1], dim=0)  # a synonym is nearer than a relation
    again = embed_phrases(["metal"])
    assert torch.equal(again[0], e[3])
    again[0].zero_()  # a returned tensor is a copy: the cache is untouched
    assert embed_phrases(["metal"]).abs().sum() > 0
    with pytest.raises(TextModelError, match="empty"):
        embed_phrases(["  "])


def test_sentence_embeddings_are_unit_norm_cached_and_match_fp32():
    torch.set_num_threads(1)
    texts = ["how many mug are there ?", "could you count the mug for me ?", "pick up the left mug .", "is there a red bowl ?"]
    e = sentence_embedder()(texts)  # 4 new sentences: bf16 (SentenceEmbedder.BF16_FROM)
    assert e.shape == (4, 384) and torch.allclose(e.norm(dim=1), torch.ones(4), atol=1e-5)
    fp32 = torch.nn.functional.normalize(embed_phrases(texts), dim=-1)  # the same mean pooling, fp32
    assert (e * fp32).sum(1).min() > 0.999  # bf16 changes the ranking of nothing the prior compares
    alone = sentence_embedder()(["where is the green cup ?"])  # one new sentence: fp32
    assert (alone[0] @ torch.nn.functional.normalize(embed_phrases(["where is the green cup ?"]), dim=-1)[0]) > 0.99999
    assert (e[0] @ e[1]) > (e[0] @ e[2])  # counting is nearer counting than picking up
    again = sentence_embedder()(["How many  mug are there ?"])
    assert torch.equal(again[0], e[0])  # normalised text, cached
    again[0].zero_()
    assert sentence_embedder()([texts[0]]).abs().sum() > 0  # a copy, not the cache
    with pytest.raises(TextModelError, match="empty"):
        sentence_embedder()([" "])
    with pytest.raises(TextModelError, match="glove"):
        sentence_embedder("glove")


def test_static_mode_and_glove():
    assert phrase_embedder("minilm", "static")(["cyan", "blue"]).shape == (2, 384)
    g = load_glove()
    assert g.dim == 50 and "cyan" in g and g.vector("zzqqxx-notaword") is None
    assert embed_phrases(["soda drink"], text_model="glove").shape == (1, 50)
    with pytest.raises(TextModelError, match="GloVe"):
        embed_phrases(["zzqqxx-notaword"], text_model="glove")


def test_distilbert_by_name_fails_with_a_clear_offline_message():
    with pytest.raises(TextModelError, match="not available offline.*minilm"):
        load_tokenizer(DISTILBERT)
