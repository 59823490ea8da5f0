"""Issue 17: grounders training without the split's questions file stops, naming it (it trained the
spatial part only and exited 0)."""

import pytest

from nsman.data.features import FeatureCache
from nsman.data.grounding import build_split
from nsman.scene.dataset import QuestionDataError, questions_path


def test_grounders_training_with_the_questions_file_missing_names_it(tmp_path):
    with pytest.raises(QuestionDataError, match=r"questions/train.jsonl: no such question file .*generate"):
        build_split(tmp_path, "train", FeatureCache(meta={"dim": 4}))


def test_grounders_training_with_a_truncated_questions_file_names_the_line(tmp_path):
    q = questions_path(tmp_path, "train")
    q.parent.mkdir(parents=True)
    q.write_text('{"scene_id": "s", "program": "scene count"}\n{"scene_id": "s", "prog')
    with pytest.raises(QuestionDataError, match=r"train.jsonl:2: malformed JSON"):
        build_split(tmp_path, "train", FeatureCache(meta={"dim": 4}))


def test_val_split_reads_no_questions(tmp_path):
    split = build_split(tmp_path, "val", FeatureCache(meta={"dim": 4}), with_positives=False)
    assert split is not None
