"""Stage ``parser_manip`` end to end on the tiny dataset: pairs from the manipulation generators, a
parser checkpoint to start from, the grown vocabulary, a self-describing drop-in parser checkpoint,
and the one-line error for missing pairs."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
import torch

from nsman.checkpoint import CONFIG_KEY, load_module
from nsman.models.components.seq2seq import SPECIALS
from nsman.models.components.tags import CONCEPT_TAGS
from nsman.models.lit_parser import LitParser, example_of
from nsman.models.parser import Parser
from nsman.pipelines.train import run as run_train
from nsman.questions import manipulation as ins
from nsman.scene.dataset import load_questions
from nsman.scene.io import load_scene
from tests.compose import compose_config

SMALL = {"hidden": 48, "embed": 24, "answer_types": True}


def _vocab(records: list[dict]) -> list[str]:
    words = sorted({t for r in records for t in example_of(r).query.tokens} - set(CONCEPT_TAGS))
    return list(SPECIALS) + list(CONCEPT_TAGS) + words


def _parser_ckpt(path: Path, records: list[dict]) -> None:
    """A (briefly trained) parser-stage checkpoint of the question records' vocabulary."""
    torch.manual_seed(0)
    lit = LitParser(in_vocab=_vocab(records), **SMALL)
    opt = torch.optim.Adam(lit.parameters(), lr=3e-3)
    ex = [example_of(r) for r in records]
    for _ in range(3):
        for i in range(0, len(ex), 32):
            loss, _ = lit.supervised_loss(ex[i:i + 32])
            opt.zero_grad()
            loss.backward()
            opt.step()
    module = {"_target_": "nsman.models.lit_parser.LitParser", "in_vocab": list(lit.in_vocab.tokens), **SMALL}
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": lit.state_dict(), CONFIG_KEY: {"module": module}}, path)


def _pairs(dataset: Path, split: str, n: int, seed: int) -> list[dict]:
    out = []
    scenes = sorted((dataset / "scenes" / split).glob("*/scene.json"))
    for k, p in enumerate(scenes[:n]):
        for j, r in enumerate(ins.manipulation_records(load_scene(p), random.Random(seed + k), 8)):
            out.append({"id": f"{split}_{k}_{j}", **r})
    return out


@pytest.fixture(scope="module")
def manip_run(tiny_dataset, tmp_path_factory):
    torch.set_num_threads(1)
    mp = pytest.MonkeyPatch()
    mp.setattr(ins, "graspable", lambda o: True)  # sampled layouts carry no grasp annotation
    pairs_dir = tiny_dataset / "manip_test"
    pairs_dir.mkdir(exist_ok=True)
    train, held = _pairs(tiny_dataset, "train", 8, 0), _pairs(tiny_dataset, "val", 3, 100)
    mp.undo()
    for name, rows in (("train.jsonl", train), ("held_out.jsonl", held)):
        (pairs_dir / name).write_text("".join(json.dumps(r) + "\n" for r in rows))
    root = tmp_path_factory.mktemp("manip")
    ckpt_dir = root / "checkpoints" / "mini"
    _parser_ckpt(ckpt_dir / "parser.ckpt", load_questions(tiny_dataset, "train")[:300])
    cfg = compose_config("train", root, "logger=none", "stage=parser_manip", "model.tagger_ckpt=null",
                         "trainer.max_epochs=8", "datamodule.replay=100", "datamodule.n_val=40",
                         "datamodule.pairs_dir=manip_test", "model.lr=3e-3", dataset=tiny_dataset)
    out = run_train(cfg)
    return root, ckpt_dir, out, train, held


def test_stage_fine_tunes_from_the_parser_checkpoint_and_grows_the_vocabulary(manip_run):
    root, ckpt_dir, out, train, held = manip_run
    assert Path(out["checkpoint"]) == ckpt_dir / "parser_manip.ckpt"
    ck = torch.load(out["checkpoint"], map_location="cpu", weights_only=False)
    ft = ck[CONFIG_KEY]["finetune"]
    assert ft["source"] == str(ckpt_dir / "parser.ckpt")  # no reinforce.ckpt here
    assert ft["pairs"] == len(train) and ft["replay"] == 100
    before, after = ft["manip_acc"]
    assert after > before, ft  # the held-out pairs' phrasings are learnt
    assert out["metrics"]["manip/acc"] == pytest.approx(after)
    assert "put" in ft["new_words"] and "put" in ck[CONFIG_KEY]["module"]["parser_module"]["in_vocab"]
    # the program prior learns the pairs' and replayed questions' programs (the source parser had no examples)
    ex = ck[CONFIG_KEY]["module"]["parser_module"]["exemplars"]
    assert len(ex) == len({tuple(e) for e in ex}) and any(steps.endswith("pick_and_place") for _, steps in ex)
    assert any(steps.endswith(("count", "exist")) for _, steps in ex)  # a replayed question


def test_checkpoint_rebuilds_alone_as_a_drop_in_parser(manip_run):
    root, ckpt_dir, out, train, held = manip_run
    src = ckpt_dir / "parser.ckpt"
    moved = src.with_suffix(".away")
    src.rename(moved)  # the fine-tuned checkpoint needs no other file
    try:
        module = load_module(out["checkpoint"])
    finally:
        moved.rename(src)
    lang = Parser(None, module)
    assert "put" in module.in_vocab.tokens
    res = lang.parse_batch([r["words"] for r in held], [r["tags"] for r in held])
    ok = sum(p.program is not None and str(p.program).split()[-1].split("[")[0] == r["task"] for p, r in zip(res, held))
    assert ok / len(held) > 0.5  # manipulation instructions now end in their action


def test_missing_pairs_end_in_one_line_naming_the_file_and_command(manip_run, tiny_dataset, capsys):
    root = manip_run[0]
    cfg = compose_config("train", root, "logger=none", "stage=parser_manip", "model.tagger_ckpt=null",
                         "datamodule.pairs_dir=absent", dataset=tiny_dataset)
    with pytest.raises(SystemExit) as e:
        run_train(cfg)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "absent/train.jsonl does not exist" in err and "python scripts/manip_pairs.py data=tiny" in err


def test_no_source_parser_is_a_clear_error(tmp_path):
    from nsman.checkpoint import MissingInput
    from nsman.models.lit_parser_manip import LitParserManip

    with pytest.raises(MissingInput, match="reinforce.ckpt, .*parser.ckpt"):
        LitParserManip(parser_ckpts=[str(tmp_path / "reinforce.ckpt"), str(tmp_path / "parser.ckpt")])


def test_grow_vocabulary_keeps_the_trained_rows_and_outputs():
    torch.manual_seed(0)
    words = ["pick", "up", "the", "."]
    lit = LitParser(in_vocab=list(SPECIALS) + list(CONCEPT_TAGS) + words, **SMALL).eval()
    from nsman.models.components.tags import abstract

    q = abstract(["pick", "up", "the", "red", "mug", "."], ["O", "O", "O", "B-COL", "B-CAT", "O"])
    before = lit.parse_abstract([q])[0].tokens
    w0 = lit.net.embed_in.weight.detach().clone()
    new = lit.grow_vocabulary(["put", "the", "away", "put"])
    assert new == ["put", "away"]
    assert lit.in_vocab.tokens[-2:] == ["put", "away"] and lit.hparams.in_vocab == list(lit.in_vocab.tokens)
    assert lit.net.embed_in.weight.shape[0] == w0.shape[0] + 2 and lit.answer_head.embed.weight.shape[0] == w0.shape[0] + 2
    assert torch.equal(lit.net.embed_in.weight[: len(w0)], w0)
    assert lit.parse_abstract([q])[0].tokens == before  # a query of old words decodes as before
    assert lit.grow_vocabulary(["put"]) == []
