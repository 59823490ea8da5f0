"""Question datamodule: validated reading and family/template-uniform sampling."""

import json
from collections import Counter

import pytest

from nsman.data.questions import QuestionsDataModule, sample_uniform
from nsman.scene.dataset import QuestionDataError, load_questions


def _record(i, family, template):
    return {"id": f"q{i}", "words": ["is", "it", "red", "?"], "tags": ["O", "O", "B-COL", "O"],
            "abstract": ["is", "it", "COL", "?"], "program_abstract": ["scene"], "args": [], "family": family,
            "template": template, "task": "exist", "answer": "yes"}


def test_sampling_is_uniform_over_families_then_templates():
    recs = [_record(i, "a", f"a/{i % 2}") for i in range(100)] + [_record(100 + i, "b", "b/0") for i in range(10)]
    out = sample_uniform(recs, 20, seed=1, by="family")
    fam = Counter(r["family"] for r in out)
    assert fam == {"a": 10, "b": 10}
    assert Counter(r["template"] for r in out if r["family"] == "a") == {"a/0": 5, "a/1": 5}
    assert len({r["id"] for r in out}) == 20
    assert sample_uniform(recs, 20, seed=1, by="family") == out  # seeded
    assert len(sample_uniform(recs, 30, seed=0, by="family")) == 30  # b runs out: the rest come from a
    by_t = Counter(r["template"] for r in sample_uniform(recs, 6, seed=0))  # default: uniform over templates
    assert by_t == {"a/0": 2, "a/1": 2, "b/0": 2}


def _write_splits(root, n=5):
    """``root/questions/{train,val}.jsonl`` with ``n`` records each; the questions folder."""
    q = root / "questions"
    q.mkdir()
    for split in ("train", "val"):
        (q / f"{split}.jsonl").write_text("\n".join(json.dumps(_record(i, "a", "a/0")) for i in range(n)))
    return q


def test_datamodule_reads_splits_and_names_bad_files(tmp_path):
    q = _write_splits(tmp_path)
    dm = QuestionsDataModule(str(tmp_path), n_samples=3, eval_splits=["val"], batch_size=2)
    dm.setup()
    assert len(dm.train_records) == 3 and len(dm.eval_records["val"]) == 5
    assert next(iter(dm.train_dataloader()))[0]["words"] == ["is", "it", "red", "?"]
    with pytest.raises(QuestionDataError, match="gen_test.jsonl: no such question file"):
        load_questions(tmp_path, "gen_test")
    bad = _record(0, "a", "a/0")
    del bad["tags"]
    (q / "bad.jsonl").write_text(json.dumps(bad))
    with pytest.raises(QuestionDataError, match="bad.jsonl:1: record 'q0' lacks tags"):
        load_questions(tmp_path, "bad")


def test_manipulation_pairs_join_the_training_records_and_a_missing_file_is_named(tmp_path):
    """``manip_pairs``: the tagger also learns from instructions with a destination ("... into the box")."""
    from nsman.checkpoint import MissingInput

    _write_splits(tmp_path)
    dm = QuestionsDataModule(str(tmp_path), n_samples=3, eval_splits=["val"], manip_pairs=2)
    with pytest.raises(MissingInput, match=r"manip/train.jsonl does not exist.*scripts/manip_pairs.py"):
        dm.setup()
    (tmp_path / "manip").mkdir()
    pair = {**_record(0, "sort", "robot/sort"), "words": ["sort", "the", "red", "things", "into", "the", "box", "."],
            "tags": ["O", "O", "B-COL", "O", "O", "O", "O", "O"], "program": "scene filter_color[red] sort"}
    (tmp_path / "manip" / "train.jsonl").write_text("\n".join(json.dumps({**pair, "id": f"m{i}"}) for i in range(4)))
    dm = QuestionsDataModule(str(tmp_path), n_samples=3, eval_splits=["val"], manip_pairs=2)
    dm.setup()
    ids = sorted(r["id"] for r in dm.train_records)
    assert len(ids) == 5 and sum(i.startswith("m") for i in ids) == 2
    assert len(QuestionsDataModule(str(tmp_path), n_samples=3, eval_splits=["val"]).train_records) == 0  # before setup
    dm0 = QuestionsDataModule(str(tmp_path), n_samples=3, eval_splits=["val"])
    dm0.setup()
    assert all(r["id"].startswith("q") for r in dm0.train_records)  # default: none
