"""The language-parser stages end to end on a tiny generated dataset: tagger (GRU + GloVe), seq2seq
parser, self-describing checkpoints, ``Parser`` inference messages and ``eval.py task=parser``."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from nsman.checkpoint import CONFIG_KEY, load_module
from nsman.domain.words import split_words
from nsman.dsl import execute
from nsman.dsl.primitives import PRIMITIVES
from nsman.models.lit_parser import LitParser, example_of
from nsman.models.parser import Parser
from nsman.pipelines.evaluate import run as run_eval
from nsman.pipelines.train import run as run_train
from nsman.scene.io import load_scene
from tests.compose import compose_config

ROOT = Path(__file__).resolve().parents[2]


def _compose(name: str, root: Path, dataset: Path, *overrides: str):
    return compose_config(name, root, *(["logger=none"] if name == "train" else []), *overrides, dataset=dataset)


@pytest.fixture(scope="module")
def trained(tiny_dataset, tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("run")
    tag = run_train(_compose("train", root, tiny_dataset, "stage=tagger", "model.arch=gru", "datamodule.n_samples=200",
                             "trainer.max_epochs=8", "datamodule.batch_size=16", "datamodule.manip_pairs=0"))
    par = run_train(_compose("train", root, tiny_dataset, "stage=parser", "datamodule.n_samples=300", "trainer.max_epochs=15",
                             "model.hidden=96", "model.embed=48"))
    return root, tag, par


def test_stages_train_and_checkpoints_rebuild_alone(trained, tiny_dataset):
    root, tag, par = trained
    assert tag["metrics"]["val/f1"] > 0.85, tag["metrics"]
    assert 0.0 <= tag["metrics"]["gen_test/f1"] <= 1.0
    assert par["metrics"]["val/acc"] > 0.3, par["metrics"]  # 300 programs of a tiny dataset, 15 epochs
    assert Path(tag["checkpoint"]) == root / "checkpoints" / "mini" / "tagger.ckpt"
    parser = load_module(par["checkpoint"])
    assert isinstance(parser, LitParser) and parser.in_vocab is not None and "COL" in parser.in_vocab.tokens
    assert parser.net.encoder.bidirectional and parser.net.encoder.num_layers == 2 and parser.net.decoder.num_layers == 2
    # the program prior's examples: each supervised record's abstract query and steps, once each
    ex = parser.hparams.exemplars
    assert ex and parser.prior is not None and len(parser.prior) == len(ex) == len({tuple(e) for e in ex})
    assert all(set(steps.split()) <= set(PRIMITIVES) for _, steps in ex)


def test_add_exemplars_script_rebuilds_what_the_stage_wrote(trained, tiny_dataset, tmp_path):
    import importlib.util
    import shutil

    spec = importlib.util.spec_from_file_location("add_exemplars", ROOT / "scripts" / "add_exemplars.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    root, _, par = trained
    wrote = load_module(par["checkpoint"]).hparams.exemplars
    old = tmp_path / "old"
    old.mkdir()
    ck = torch.load(par["checkpoint"], map_location="cpu", weights_only=False)
    del ck[CONFIG_KEY]["module"]["exemplars"]  # as written before the prior
    ck["hyper_parameters"].pop("exemplars", None)
    torch.save(ck, old / "parser.ckpt")
    assert load_module(old / "parser.ckpt").prior is None
    script.add(old, str(tiny_dataset))
    assert load_module(old / "parser.ckpt").hparams.exemplars == wrote
    shutil.rmtree(old)


def test_parser_binds_words_and_gives_clear_messages(trained, tiny_dataset):
    root, tag, par = trained
    p = Parser.from_checkpoints(tag["checkpoint"], par["checkpoint"])
    from nsman.scene.dataset import load_questions

    recs = load_questions(tiny_dataset, "val")[:40]
    results = p.parse_batch([r["words"] for r in recs], tags=[r["tags"] for r in recs])
    right = 0
    for r, res in zip(recs, results):
        if res.ok and res.program.abstract_tokens() == r["program_abstract"]:
            scene = load_scene(tiny_dataset / "scenes" / "val" / r["scene_id"] / "scene.json")
            assert execute(res.program, scene).answer_json() == r["answer"] or dict(res.arg_spans) != {
                s: (a, b) for a, b, _k, _v, s in r["args"]}
            right += 1
    assert right > 5
    assert p.parse("").error.startswith("empty query")
    assert "don't know any of these words" in p.parse("florp zibber quux").error
    assert split_words("Pick up the coca-cola, please!") == ["pick", "up", "the", "coca-cola", ",", "please", "!"]
    ok = [r for r in results if r.ok and r.arg_spans]
    emb = ok[0].arg_embeddings("glove")
    assert set(emb) == set(ok[0].arg_spans) and next(iter(emb.values())).shape == (50,)
    assert example_of(recs[0]).target == tuple(recs[0]["program_abstract"])
    # beam search: a program per query, the other decodings distinct from it and from each other
    beams = p.parse_batch([r["words"] for r in recs], tags=[r["tags"] for r in recs], n_best=3)
    assert sum(b.ok for b in beams) >= sum(r.ok for r in results) - 2
    for b in beams:
        progs = [str(x) for x in ([b.program] if b.ok else []) + b.alternatives]
        assert len(set(progs)) == len(progs) and len(b.alternatives) <= 2


def test_eval_task_parser_prints_table2_and_table4(trained, tiny_dataset, capsys):
    root, _, _ = trained
    out = run_eval(_compose("eval", root, tiny_dataset, "task=parser", "split=gen_test"))
    text = capsys.readouterr().out
    assert "| Parser, GT perception |" in text and "| GT perception + GT tags |" in text and "REF" in text
    assert set(out["table2"]) >= {"Count", "Exist", "Compare Number", "Compare Attribute", "Query", "REF", "Overall"}
    assert set(out["table4"]) == {"category", "color", "material", "open", "Overall"}
    assert 0 <= out["table2"]["Overall"] <= 100 and out["gt_tags"]["table4"]["Overall"] >= 0
    missing = _compose("eval", root, tiny_dataset, "task=parser", "task.parser_ckpt=/nonexistent/parser.ckpt")
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:  # eval.py prints the missing input in one line, exit code 2
        run_eval(missing)
    assert e.value.code == 2
    assert "parser_ckpt: /nonexistent/parser.ckpt does not exist; train it first: python train.py stage=parser" in capsys.readouterr().err


def test_inference_benchmark_prints_rates(trained, tiny_dataset, capsys):
    from benchmarks.inference import main

    root, tag, par = trained
    assert main(["--data-dir", str(tiny_dataset), "--n", "24", "--batch", "8", "--tagger-ckpt", tag["checkpoint"],
                 "--parser-ckpt", par["checkpoint"], "--backend", "symbolic"]) == 0
    text = capsys.readouterr().out
    assert "| symbolic (GT scene graphs) | batched (8) |" in text and "| one at a time |" in text and "queries/s" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| symbolic")]
    assert len(rows) == 2 and all(ln.rstrip(" |").endswith("%") for ln in rows)  # accuracy against the gold answers
    assert main(["--data-dir", str(tiny_dataset), "--parser-ckpt", "/nonexistent.ckpt", "--tagger-ckpt",
                 tag["checkpoint"]]) == 2
    assert "/nonexistent.ckpt does not exist; train it first: python train.py stage=reinforce" in capsys.readouterr().out
    # the neural backend needs the grounders (none trained here): one line naming the file
    assert main(["--data-dir", str(tiny_dataset), "--n", "4", "--tagger-ckpt", tag["checkpoint"], "--parser-ckpt",
                 par["checkpoint"], "--ckpt-dir", str(root / "none"), "--backend", "neural"]) == 2
    assert "grounders.ckpt does not exist; train it first: python train.py stage=grounders" in capsys.readouterr().out
