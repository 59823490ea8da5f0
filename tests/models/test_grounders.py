"""Concept grounders: losses, the concept memory, and stage training end to end on a synthetic cache."""

from __future__ import annotations

import pytest
import torch

from nsman.domain.colour_names import colour_rgb
from nsman.models.components.concept_memory import ConceptMemory, hashing_embedder
from nsman.models.components.grounders import (
    HYPER_INPUTS,
    Grounders,
    SpatialGrounder,
    VisualGrounder,
    hinge_loss,
    location_scores,
)
from nsman.perception.relation_features import relation_features
from nsman.scene.relations import hyper_relation_tensor
from tests.models.grounding_fixture import trained_tiny

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def trained():
    """The grounders stage trained once per session on the tiny synthetic dataset: (ckpt, data dir, metrics)."""
    return trained_tiny()


def test_hinge_loss_is_zero_only_when_every_negative_is_beaten_by_the_margin():
    sim = torch.tensor([[0.9, 0.1], [0.2, 0.8]])
    none_pos = torch.zeros(2, 2, dtype=torch.bool)
    assert hinge_loss(sim, none_pos, 0.2) == 0
    close = torch.tensor([[0.9, 0.8], [0.2, 0.8]])
    assert hinge_loss(close, none_pos, 0.2) > 0
    # a pair marked positive is never a negative
    assert hinge_loss(close, torch.tensor([[False, True], [True, False]]), 0.2) == 0


def test_grounder_shapes_and_location_aggregation():
    vg = VisualGrounder(10, 6, 8)
    s = vg(torch.randn(5, 10), torch.randn(3, 6))
    assert s.shape == (5, 3) and s.abs().max() <= 1 + 1e-5
    sg = SpatialGrounder(21, 6, 8)
    assert sg(torch.randn(4, 4, 21), torch.randn(2, 6)).shape == (2, 4, 4)
    assert sg(torch.randn(4, 4, 4, 21), torch.randn(2, 6)).shape == (2, 4, 4, 4)
    logits = torch.full((3, 3), -20.0)
    logits[0, 1] = logits[0, 2] = logits[1, 2] = 20.0
    mask = torch.tensor([True, True, True])
    assert torch.allclose(location_scores(logits, mask), torch.tensor([2.0, 1.0, 0.0]), atol=1e-4)
    assert torch.allclose(location_scores(logits, torch.tensor([True, False, True])), torch.tensor([1.0, 0.0, 0.0]), atol=1e-4)


def test_hyper_inputs_carry_the_boxes_hyper_tests_only_in_delta_zeta():
    boxes = torch.tensor([[0.0, 0.0, 0, .1, .1, .1], [0.3, 0.0, 0, .1, .1, .1], [0.0, 0.5, 0, .1, .1, .1],
                          [0.9, 0.9, 0, .2, .1, .1]])
    rel = relation_features(boxes)
    for mode in HYPER_INPUTS:
        g = Grounders(4, 6, 8, 8, hyper_input=mode)
        x = g.hyper_inputs(rel)
        assert x.shape == (4, 4, 4, g.hyper.feat.in_features)
        assert g.hyper(x, torch.randn(2, 6)).shape == (2, 4, 4, 4)
    x = Grounders(4, 6, 8, 8, hyper_input="delta_zeta").hyper_inputs(rel)
    zeta = torch.from_numpy(hyper_relation_tensor(boxes.numpy())).permute(1, 2, 3, 0).float()
    assert torch.equal(x[..., -2:], zeta)
    assert x[0, 1, 2, -2] == 1 and x[0, 2, 1, -1] == 1  # object 0 is closer to 1 than to 2
    assert Grounders(4, 6, 8, 8, hyper_input="delta_zeta").hyper_inputs(rel[:0, :0]).shape[:3] == (0, 0, 0)


def test_concept_memory_embeds_values_words_and_new_concepts():
    mem = ConceptMemory("hashing", embedder=hashing_embedder).build()
    keys, mat = mem.matrix(("category", "open"))
    assert len(keys) == mat.shape[0] and ("open", "can_sprite") in keys
    red = mem.embed_word(("color",), "red")
    assert torch.allclose(red, mem.tables["color"].embeddings[mem.tables["color"].index("red")])
    # a word outside the vocabulary (and the colour lexicon) still embeds, by the text model
    assert colour_rgb("reddishy") is None
    assert mem.embed_word(("color",), "reddishy").shape == red.shape
    assert not torch.allclose(mem.embed_word(("color",), "reddishy"), red)
    # a colour name outside the vocabulary grounds as the trained colour the lexicon puts nearest
    blue = mem.tables["color"].embeddings[mem.tables["color"].index("blue")]
    assert mem.resolve(("color",), "cyan") == ("color", "blue")  # held out: no stored word
    assert torch.equal(mem.embed_word(("color",), "navy blue"), blue) and mem.nearest(("color",), "cyan")[1] == "blue"
    assert mem.resolve(("material",), "cyan") is None  # the lexicon is for colour arguments only
    # a stored training word grounds as its concept, exactly; a held-out word by its own embedding
    left = mem.tables["relation"].embeddings[mem.tables["relation"].index("left")]
    assert mem.value_of(("relation",), "left of") == ("relation", "left")
    assert torch.equal(mem.embed_word(("relation",), "left of"), left)
    assert torch.equal(mem.embed_word(("relation",), "Left  of"), left)  # normalised like value_of
    assert mem.nearest(("relation",), "to the left") == ("relation", "left")
    mem.add("color", "teal", ["teal", "teal coloured"])
    assert "teal" in mem.values("color") and mem.value_of(("color",), "teal coloured") == ("color", "teal")
    state = mem.get_extra_state()
    other = ConceptMemory("hashing", embedder=hashing_embedder)
    other.set_extra_state(state)
    assert other.values("color") == mem.values("color")
    assert torch.equal(other.embed_word(("color",), "teal"), mem.embed_word(("color",), "teal"))


def test_stage_trains_and_checkpoint_rebuilds_with_its_memory(trained):
    from nsman.checkpoint import load_module

    ckpt, _, metrics = trained
    for a in ("color", "material", "category"):
        assert metrics[f"val/acc_{a}"] >= 0.9, metrics
    assert metrics["val/f1_left"] > 0.8 and metrics["val/f1_closer"] > 0.8, metrics
    module = load_module(ckpt)
    mem = module.model.memory
    assert mem.built and "red" in mem.values("color")
    assert torch.isfinite(module.model.filter_floor).all()
    assert module.model.v_std.ne(1).any()  # standardisation statistics travel in the checkpoint
