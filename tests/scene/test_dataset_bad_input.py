"""Issue 17: the dataset reader names the bad file / field and refuses incomplete splits."""

import json

import pytest

from nsman.checkpoint import InputError, MissingInput
from nsman.scene.dataset import (
    QuestionDataError,
    camera_from_meta,
    load_meta,
    read_jsonl,
    scene_dirs,
    scene_id,
    split_dir,
)
from nsman.scene.io import SceneValidationError


def _split(root, split, n):
    for i in range(n):
        (split_dir(root, split) / scene_id(split, i)).mkdir(parents=True)


def test_scene_dirs_with_meta_names_a_deleted_scene_folder(tmp_path):
    _split(tmp_path, "train", 3)
    (split_dir(tmp_path, "train") / scene_id("train", 1)).rmdir()
    assert len(scene_dirs(tmp_path, "train")) == 2  # without meta: what is there
    with pytest.raises(SceneValidationError, match=r"meta.json records 3 scenes; missing \['train_000001'\]"):
        scene_dirs(tmp_path, "train", meta={"splits": {"train": 3}})


def test_scene_dirs_with_meta_names_an_extra_scene_folder(tmp_path):
    _split(tmp_path, "val", 2)
    with pytest.raises(SceneValidationError, match=r"unexpected \['val_000001'\]"):
        scene_dirs(tmp_path, "val", meta={"splits": {"val": 1}})
    assert [d.name for d in scene_dirs(tmp_path, "val", meta={"splits": {"val": 2}})] == ["val_000000", "val_000001"]


def test_missing_split_folder_is_missing_input(tmp_path):
    with pytest.raises(MissingInput, match=r"scenes/train: no such split folder"):
        scene_dirs(tmp_path, "train")


@pytest.mark.parametrize("camera, field", [({}, r"camera\.width: missing"),
                                           ({"width": "abc", "height": 2, "position": [0, 0, 1], "target": [0, 0, 0],
                                             "fovy_deg": 45}, r"camera\.width/height: expected positive integers"),
                                           ({"width": 4, "height": 2, "position": [0, 0], "target": [0, 0, 0],
                                             "fovy_deg": 45}, r"camera\.position: expected a list of 3 numbers")])
def test_camera_from_meta_names_the_field(camera, field):
    with pytest.raises(SceneValidationError, match=field):
        camera_from_meta({"camera": camera})


def test_binary_meta_json_names_the_file(tmp_path):
    (tmp_path / "meta.json").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xff")
    with pytest.raises(SceneValidationError, match=r"meta.json: not UTF-8 text"):
        load_meta(tmp_path)
    (tmp_path / "meta.json").write_text("[1, 2]")
    with pytest.raises(SceneValidationError, match=r"meta.json: expected a JSON object"):
        load_meta(tmp_path)


def test_truncated_questions_jsonl_names_the_line(tmp_path):
    p = tmp_path / "train.jsonl"
    p.write_text(json.dumps({"id": "q1"}) + "\n" + json.dumps({"id": "q2", "words": ["a"]})[:12] + "\n")
    with pytest.raises(QuestionDataError, match=r"train.jsonl:2: malformed JSON"):
        read_jsonl(p)


def test_questions_record_that_is_a_list_names_the_line(tmp_path):
    p = tmp_path / "train.jsonl"
    p.write_text('{"id": "q1"}\n["not", "a", "record"]\n')
    with pytest.raises(QuestionDataError, match=r"train.jsonl:2: expected a JSON object, got a list"):
        read_jsonl(p)


def test_non_utf8_questions_file_is_an_input_error(tmp_path):
    p = tmp_path / "train.jsonl"
    p.write_bytes(b'{"id": "\xff"}\n')
    with pytest.raises(InputError, match=r"train.jsonl: not UTF-8 text"):
        read_jsonl(p)
