"""ConceptMemory: what a concept is embedded from (never the gen_test split's held-out words)."""

from __future__ import annotations

import torch

from nsman.models.components.concept_memory import ConceptMemory


def _row(mem: ConceptMemory, kind: str, value: str) -> torch.Tensor:
    t = mem.tables[kind]
    return t.embeddings[t.index(value)]


def test_a_concept_named_only_by_heldout_words_is_embedded_from_its_value_name():
    mem = ConceptMemory(text_model="hashing").build()
    t = mem.tables["open"]
    j = t.index("juice_berry")
    assert not t.words[j] and t.heldout[j]  # no training word, held-out names only
    assert torch.allclose(_row(mem, "open", "juice_berry"), mem.embed_words(["juice berry"])[0])
    held = mem.embed_words(list(t.heldout[j])).mean(0)
    assert not torch.allclose(_row(mem, "open", "juice_berry"), held)
    # a concept with training words keeps them (held-out ones left out)
    assert torch.allclose(_row(mem, "open", "can_coke"), mem.embed_words(["coca-cola"])[0])


def test_a_saved_memory_built_from_heldout_words_is_re_embedded_on_load():
    mem = ConceptMemory(text_model="hashing").build()
    state = mem.get_extra_state()
    t = state["tables"]["open"]
    j = t["values"].index("pringles_sour_cream")
    old = t["embeddings"].clone()
    old[j] = mem.embed_words(list(t["heldout"][j])).mean(0)  # the rule before: from the held-out names
    state["tables"]["open"] = {**t, "embeddings": old}
    state.pop("unnamed")  # a memory saved before the rule carries no such key
    loaded = ConceptMemory(text_model="hashing")
    loaded.set_extra_state(state)
    assert torch.allclose(_row(loaded, "open", "pringles_sour_cream"), mem.embed_words(["pringles sour cream"])[0])
    k = t["values"].index("can_coke")
    assert torch.equal(_row(loaded, "open", "can_coke"), old[k])  # named concepts load as saved


def test_a_memory_saved_under_the_rule_loads_as_saved(monkeypatch):
    """No re-embedding (no text model call) for a memory saved with the value-name rule."""
    mem = ConceptMemory(text_model="hashing").build()
    state = mem.get_extra_state()
    loaded = ConceptMemory(text_model="hashing")
    monkeypatch.setattr(loaded, "_reembed_unnamed", lambda: (_ for _ in ()).throw(AssertionError("re-embedded")))
    loaded.set_extra_state(state)
    assert torch.equal(_row(loaded, "open", "juice_berry"), _row(mem, "open", "juice_berry"))
