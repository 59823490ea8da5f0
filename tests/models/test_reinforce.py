"""LitReinforce without a trainer: rewards from executed sampled programs, the moving-average baseline,
the policy-gradient sign, and the checkpoint config that rebuilds it with no parser file."""

from __future__ import annotations

import pytest
import torch

from nsman.data.features import SceneFeatures
from nsman.models.components.seq2seq import SPECIALS
from nsman.models.components.tags import CONCEPT_TAGS, abstract
from nsman.models.lit_grounders import LitGrounders
from nsman.models.lit_parser import LitParser
from nsman.models.lit_reinforce import LitReinforce
from nsman.models.neural_backend import NeuralBackend
from nsman.models.nsman import NSMAN
from nsman.models.parser import Parser

WORDS = ["how", "many", "things", "are", "there", "?"]


@pytest.fixture()
def module():
    torch.manual_seed(0)
    parser = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + WORDS, hidden=32, embed=16)
    m = LitReinforce(parser_module=parser, lr=1e-2, samples_per_question=1)
    n = 5
    feats = SceneFeatures("s0", torch.arange(1, n + 1), torch.zeros(n, 4), torch.rand(n, 6))
    # `scene count` grounds nothing: tiny untrained grounders over the scene's (zero) features
    probe = LitGrounders(text_model="hashing")
    grounders = LitGrounders(visual_dim=4, text_dim=probe.memory.dim, text_model="hashing", joint_dim=8, spatial_dim=8)
    m._frozen = {"model": NSMAN(Parser(None, m.parser), NeuralBackend(grounders.model, {"s0": feats}), {"s0": feats})}
    rec = {"id": "q0", "scene_id": "s0", "words": WORDS, "tags": ["O"] * 6, "answer": n, "task": "count"}
    m._queries = {"q0": abstract(WORDS, ["O"] * 6)}
    return m, rec


def _ids(m, tokens: list[str]) -> torch.Tensor:
    return torch.tensor([m.out_vocab.encode(tokens) + [2]])  # <END> = 2


def test_reward_is_one_only_for_the_right_executed_answer(module):
    m, rec = module
    q = m._queries["q0"]
    att = torch.full((1, 4, len(q.tokens)), 1.0 / len(q.tokens))
    assert m.rewards([rec], [q], _ids(m, ["scene", "count"]), att).tolist() == [1.0]
    assert m.rewards([rec], [q], _ids(m, ["scene", "exist"]), att).tolist() == [0.0]  # "yes" != 5
    assert m.rewards([rec], [q], _ids(m, ["scene", "filter_color[COL]", "count"]), att).tolist() == [0.0]  # no COL word
    assert m.rewards([rec], [q], _ids(m, ["count"]), att).tolist() == [0.0]  # ill-typed: a Failure, no reward


def test_baseline_moves_with_decay_and_gradient_favours_rewarded_samples(module, monkeypatch):
    m, rec = module
    rewards = iter([torch.tensor([1.0]), torch.tensor([0.0])])
    monkeypatch.setattr(m, "rewards", lambda *a: next(rewards))
    monkeypatch.setattr(m, "log", lambda *a, **k: None)
    loss = m.training_step([rec], 0)
    assert m.baseline == pytest.approx(1.0)  # initialised from the first batch
    assert loss.item() == pytest.approx(0.0, abs=1e-6)  # r - b = 0: no update
    m.training_step([rec], 1)
    assert m.baseline == pytest.approx(0.9 * 1.0 + 0.1 * 0.0)
    # a rewarded sample (r > b): one gradient step on its loss raises its log-probability
    m.baseline = 0.0
    seen = []
    monkeypatch.setattr(m, "rewards", lambda recs, qs, ids, alpha: (seen.append(ids), torch.tensor([1.0]))[1])
    m.parser.net.eval()
    loss = m.training_step([rec], 2)
    q, ids = m._queries["q0"], seen[0]
    before = _seq_logp(m, q, ids)
    assert loss.item() == pytest.approx(-before, rel=1e-4)  # -(r - b) * sum log pi
    loss.backward()
    with torch.no_grad():
        for p in m.parser.parameters():
            if p.grad is not None:
                p -= 0.05 * p.grad
    assert _seq_logp(m, q, ids) > before


def _seq_logp(m, q, ids: torch.Tensor) -> float:
    """Teacher-forced log-probability of a sampled sequence (up to and including <END>) under the
    parser's policy: the softmax over the tokens its grammar allows."""
    row = ids[0].tolist()
    row = row[: row.index(2) + 1] if 2 in row else row
    src, lengths = m.parser._src([q])
    tgt_in = torch.tensor([[1] + row[:-1]])
    with torch.no_grad():
        logits, _ = m.parser.net(src, lengths, tgt_in)
        logits[:, :, 0] = float("-inf")
        logits[:, :, 1] = float("-inf")
        if m.parser.hparams.constrained:
            from nsman.models.components.grammar import gold_masks

            logits = logits.masked_fill(~gold_masks(m.parser.out_vocab.tokens, [q], torch.tensor([row])), float("-inf"))
        lp = logits.log_softmax(-1)[0, torch.arange(len(row)), torch.tensor(row)]
    return float(lp.sum())


def test_checkpoint_config_carries_the_parser(module):
    m, _ = module
    m.parser.attach_run_config({"module": {"_target_": "nsman.models.lit_parser.LitParser", "in_vocab": m.in_vocab.tokens,
                                           "hidden": 32, "embed": 16}})
    again = LitReinforce(parser_module=m.parser)
    again.attach_run_config({"module": {"_target_": "nsman.models.lit_reinforce.LitReinforce"}})
    inner = again.run_config["module"]["parser_module"]
    assert inner["in_vocab"] == m.in_vocab.tokens
    rebuilt = LitReinforce(parser_module=inner)  # no parser file needed
    rebuilt.load_state_dict(again.state_dict())
    assert rebuilt.in_vocab.tokens == m.in_vocab.tokens
    assert all(k.startswith("parser.") for k in rebuilt.state_dict())  # grounders are not in the checkpoint


def test_supervised_anchor_uses_the_parser_stages_own_programs(module, tiny_dataset, monkeypatch):
    """supervised_weight > 0: the parser stage's sample (n_samples / seed / sample_by of its run config)
    of this dataset's training split, and a loss term of that weight on a batch of it."""
    from nsman.data.questions import QuestionsDataModule
    from nsman.models.lit_parser import example_of

    m, rec = module
    m.hparams.dataset_dir, m.hparams.supervised_weight, m.hparams.supervised_batch = str(tiny_dataset), 2.0, 4
    with pytest.raises(ValueError, match="supervised_weight=0"):
        m.supervised_examples()  # a parser checkpoint without its training sample in the run config
    m.parser.run_config = {"datamodule": {"n_samples": 12, "seed": 3, "sample_by": "template"}}
    dm = QuestionsDataModule(str(tiny_dataset), n_samples=12, seed=3, eval_splits=())
    dm.setup()
    sup = m.supervised_examples()
    assert sup == [example_of(r) for r in dm.train_records] and len(sup) == 12
    monkeypatch.setattr(m, "log", lambda *a, **k: None)
    monkeypatch.setattr(m, "rewards", lambda *a: torch.tensor([1.0]))
    m.baseline = 1.0  # r - b = 0: only the supervised term is left
    m._frozen["supervised"] = sup
    m.parser.hparams.word_dropout = 0.0
    m.parser.eval()  # as during REINFORCE (on_train_epoch_start): no dropout
    seen = []
    real_loss = m.parser.loss
    monkeypatch.setattr(m.parser, "loss", lambda ex, wd=0.0: (seen.append(ex), real_loss(ex, wd))[1])
    loss = m.training_step([rec], 0)
    assert len(seen) == 1 and len(seen[0]) == 4 and all(e in sup for e in seen[0])
    ce, attn, ans = real_loss(seen[0])
    h = m.parser.hparams
    assert loss.item() == pytest.approx(2.0 * (ce + h.attn_weight * attn + h.answer_weight * ans).item(), rel=1e-5)
    assert loss.item() > 0
    m._frozen.pop("supervised")
    assert m.training_step([rec], 1).item() == pytest.approx(0.0, abs=1e-6)  # pure REINFORCE: r - b = 0


def test_answer_head_learns_the_types_of_gold_answers(monkeypatch):
    """answer_weight > 0: the parser's answer-type head is trained toward the types the gold answer can
    have (an integer: Int or Obj), from question-answer pairs only."""
    from nsman.dsl.primitives import Type
    from nsman.models.components.answer_type import TYPE_INDEX

    torch.manual_seed(0)
    parser = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + WORDS, hidden=32, embed=16, answer_types=True,
                       word_dropout=0.0)
    m = LitReinforce(parser_module=parser, lr=1e-2, answer_weight=1.0)
    rec = {"id": "q0", "scene_id": "s0", "words": WORDS, "tags": ["O"] * 6, "answer": 5, "task": "count"}
    m._queries = {"q0": abstract(WORDS, ["O"] * 6), "q1": None}
    monkeypatch.setattr(m, "log", lambda *a, **k: None)
    monkeypatch.setattr(m, "rewards", lambda *a: torch.tensor([0.0]))
    m.baseline = 0.0  # r - b = 0: only the answer-type term is left
    m.parser.eval()
    al = m.answer_loss([rec, {**rec, "id": "q1"}])  # an untaggable question is left out
    probs = m.parser.answer_probs([m._queries["q0"]])[0]
    assert al.item() == pytest.approx(-float(torch.log(probs[TYPE_INDEX[Type.INT]] + probs[TYPE_INDEX[Type.OBJ]])), rel=1e-4)
    assert m.training_step([rec], 0).item() == pytest.approx(al.item(), rel=1e-5)  # nothing rewarded: the answer's types
    # a rewarded sample names the type: a count, not an object, answered 5
    ids = torch.tensor([m.out_vocab.encode(["scene", "count"]) + [2], m.out_vocab.encode(["scene", "unique"]) + [2]])
    rewarded = m.rewarded_types([rec, rec], ids, torch.tensor([1.0, 0.0]))
    assert rewarded == {"q0": {Type.INT}}
    assert m.answer_loss([rec], rewarded).item() == pytest.approx(-float(torch.log(probs[TYPE_INDEX[Type.INT]])), rel=1e-4)
    opt = torch.optim.Adam(m.parser.answer_head.parameters(), lr=5e-2)
    for _ in range(30):
        opt.zero_grad()
        m.answer_loss([rec]).backward()
        opt.step()
    assert m.parser.answer_sets([m._queries["q0"]])[0] <= {Type.INT, Type.OBJ}
    assert m.answer_loss([{**rec, "id": "q1"}]) is None


def test_grown_vocabulary_starts_as_unk_and_rides_in_the_checkpoint_config(module):
    """REINFORCE's ``grow_vocabulary``: new words get rows copied from <UNK> (the parser reads a question of
    them exactly as before, as unknown words), and the stage's checkpoint config rebuilds the grown parser."""
    m, _ = module
    m.parser.attach_run_config({"module": {"_target_": "nsman.models.lit_parser.LitParser",
                                           "in_vocab": list(m.in_vocab.tokens), "hidden": 32, "embed": 16}})
    m = LitReinforce(parser_module=m.parser)
    m.attach_run_config({"module": {"_target_": "nsman.models.lit_reinforce.LitReinforce"}})
    m.parser.eval()
    q = abstract(["how", "many", "gizmos", "exist", "?"], ["O"] * 5)
    before = m.parser.parse_abstract([q])[0].tokens
    src_before = m.parser._src([q])
    new = m.grow_parser_vocabulary(["gizmos", "exist", "how"], init="unk")
    assert new == ["gizmos", "exist"]
    src_after = m.parser._src([q])
    assert not torch.equal(src_before[0], src_after[0])  # the words now have ids of their own ...
    assert m.parser.parse_abstract([q])[0].tokens == before  # ... whose rows are <UNK>'s: same decoding
    inner = m.run_config["module"]["parser_module"]
    assert inner["in_vocab"][-2:] == ["gizmos", "exist"]
    rebuilt = LitReinforce(parser_module=inner)
    rebuilt.load_state_dict(m.state_dict())
    assert rebuilt.in_vocab.tokens == m.in_vocab.tokens
