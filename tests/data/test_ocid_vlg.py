"""The OCID-VLG loader on tests/fixtures/ocid_vlg (built by tests/fixtures/make_realdata_fixtures.py), the
grasp conversion on hand-computed rectangles, and the validator on corrupted copies of the fixture."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nsman.checkpoint import ConfigError, InputError, MissingInput
from nsman.data.format_problems import DataFormatError, errors
from nsman.data.ocid_vlg import (
    OcidClassMap,
    OCIDVLGDataset,
    grasp_rects,
    parse_class_dict,
    read_expressions,
    validate_ocid_vlg,
)

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "ocid_vlg"
SEQ_A = "ARID20/table/top/seq05"
IMG_A1, IMG_A2 = "result_2018-08-21-14-44-31.png", "result_2018-08-21-14-45-10.png"


@pytest.fixture
def root(tmp_path: Path) -> Path:
    shutil.copytree(FIXTURE, tmp_path / "ocid")
    return tmp_path / "ocid"


def train_file(root: Path) -> Path:
    return root / "refer" / "multiple" / "train_expressions.json"


def edit_record(root: Path, i: int, **changes) -> Path:
    path = train_file(root)
    data = json.loads(path.read_text())
    for k, v in changes.items():
        if v is None:
            data["data"][i].pop(k)
        else:
            data["data"][i][k] = v
    path.write_text(json.dumps(data))
    return path


# ---------------------------------------------------------------------------------------- grasps
def test_grasp_conversion_on_hand_computed_rectangles():
    corners = np.array([
        [[10, 20], [10, 24], [18, 24], [18, 20]],  # p1 -> p4 along +x: w 8, h 4, theta 0
        [[30, 20], [28.4, 21.2], [31.4, 25.2], [33, 24]],  # p4 - p1 = (3, 4): w 5, h 2, atan2(3, 4) = 36.87 -> -53.13
        [[40, 10], [36, 10], [36, 18], [40, 18]],  # p4 - p1 = (0, 8), along +y: atan2(0, 8) = 0 -> +90
    ], float)
    np.testing.assert_allclose(grasp_rects(corners), [
        [14, 22, 8, 4, 0],
        [30.7, 22.6, 5, 2, -53.13010235],
        [38, 14, 8, 4, 90],
    ], atol=1e-6)
    assert grasp_rects(np.zeros((0, 4, 2))).shape == (0, 5)


# ---------------------------------------------------------------------------------------- loading
def test_the_fixture_is_clean():
    assert validate_ocid_vlg(FIXTURE) == []


def test_train_samples():
    ds = OCIDVLGDataset(FIXTURE, "train")
    assert len(ds) == 3
    s = ds[1]
    assert (s.expression, s.target, s.target_class, s.target_idx) == ("pick up the marker", "marker_1", "marker", 42)
    assert s.record.image_filename == f"{SEQ_A},{IMG_A1}" and s.record.question_index == 1
    np.testing.assert_array_equal(s.box_xyxy, [26, 18, 36, 28])  # [x, y, w, h] = [26, 18, 10, 10]
    assert s.mask is not None and s.mask.dtype == bool and s.mask.sum() == 100
    assert s.mask[18:28, 26:36].all()
    np.testing.assert_allclose(s.grasp_corners, [[[30, 20], [28.4, 21.2], [31.4, 25.2], [33, 24]]])
    np.testing.assert_allclose(s.grasp_rects, [[30.7, 22.6, 5, 2, -53.13010235]], atol=1e-6)
    assert s.program == "scene filter_category[marker] unique"
    assert s.rgb is not None and s.rgb.shape == (48, 64, 3) and s.rgb.dtype == np.uint8
    assert ds[2].program is None and ds[2].grasp_rects.shape == (2, 5)


def test_depth_is_in_metres():
    s = OCIDVLGDataset(FIXTURE, "train")[1]
    assert s.depth is not None and s.depth.dtype == np.float32
    assert s.depth[0, 0] == pytest.approx(1.0) and s.depth[20, 30] == pytest.approx(0.948)  # 1000 mm, 948 mm


def test_versions_and_splits():
    assert len(OCIDVLGDataset(FIXTURE, "val")) == 1
    assert OCIDVLGDataset(FIXTURE, "test")[0].target_class == "stapler"
    [s] = OCIDVLGDataset(FIXTURE, "test", version="unique")
    assert s.expression == "the only apple" and s.mask is not None and s.mask.sum() == 144
    with pytest.raises(ConfigError, match="version: 'novel'"):
        OCIDVLGDataset(FIXTURE, "test", version="novel")
    with pytest.raises(ConfigError, match="split: 'dev'"):
        read_expressions(FIXTURE, "multiple", "dev")
    with pytest.raises(MissingInput, match=r"refer/novel-classes/test_expressions.json: no such file"):
        OCIDVLGDataset(FIXTURE, "test", version="novel-classes")


def test_the_class_dictionary_is_parsed_not_imported():
    cwd = os.getcwd()
    cm = parse_class_dict(FIXTURE / "OCID_sub_class_dict.py")
    assert os.getcwd() == cwd and "OCID_sub_class_dict" not in sys.modules
    assert cm.classes["marker"] == 20 and cm.instances["stapler_2"] == 62 and cm.instance_to_class[62] == 28
    assert cm.class_of("soda_can_1") == "soda_can" and cm.class_of("nope") is None


def test_a_class_map_argument_and_none(root):
    (root / "OCID_sub_class_dict.py").unlink()
    s = OCIDVLGDataset(root, "train")[0]
    assert s.target_class is None and s.target_idx is None and s.target == "apple_1"
    cm = OcidClassMap(classes={"apple": 1}, instances={"apple_1": 1, "marker_1": 2, "soda_can_1": 3},
                      instance_to_class={1: 1})
    ds = OCIDVLGDataset(root, "train", class_map=cm)
    assert (ds[0].target_class, ds[0].target_idx, ds[1].target_class) == ("apple", 1, None)


def test_the_image_cache_is_bounded_and_read_only():
    ds = OCIDVLGDataset(FIXTURE, "train", cache_size=1)
    for s in ds:
        assert s.rgb is not None and not s.rgb.flags.writeable
    info = ds._images.cache_info()
    assert info.maxsize == 1 and info.currsize == 1 and info.hits == 1  # records 0 and 1 share an image
    with pytest.raises(ConfigError, match="cache_size"):
        OCIDVLGDataset(FIXTURE, "train", cache_size=-1)


def test_images_can_be_left_out():
    s = OCIDVLGDataset(FIXTURE, "train", with_rgb=False, with_depth=False)[0]
    assert s.rgb is None and s.depth is None and s.mask is not None and s.mask.sum() == 144


# ---------------------------------------------------------------------------------------- validator
def test_missing_image(root):
    rgb = root / SEQ_A / "rgb" / IMG_A2
    rgb.unlink()
    [p] = validate_ocid_vlg(root)
    assert p.path == rgb and p.field == "file" and "train_expressions.json data[2]" in p.message
    with pytest.raises(DataFormatError, match=rf"rgb/{IMG_A2}: file: missing"):
        OCIDVLGDataset(root, "train")[2]


def test_answer_absent_from_the_mask(root):
    path = edit_record(root, 0, answer=9)
    [p] = validate_ocid_vlg(root)
    assert p.path == path and p.field == "data[0].answer"
    assert f"9 is absent from {root / SEQ_A / 'seg_mask_instances_combi' / IMG_A1}" in p.message
    assert "values [0, 1, 2, 3]" in p.message
    with pytest.raises(DataFormatError, match=r"train_expressions.json: data\[0\].answer: 9 is absent"):
        OCIDVLGDataset(root, "train")[0]


def test_box_outside_the_image(root):
    path = edit_record(root, 1, box=[60, 40, 10, 10])
    [p] = validate_ocid_vlg(root)
    assert p.path == path and p.field == "data[1].box" and "outside the 64x48 image" in p.message
    with pytest.raises(DataFormatError, match=r"data\[1\].box"):
        OCIDVLGDataset(root, "train")[1]


@pytest.mark.parametrize("grasps, field, words", [
    ([[[1, 2], [3, 4], [5, 6]]], "data[0].grasps", "shape (1, 3, 2)"),
    ([[[1, 2], [3, 4], [5, 6], [7]]], "data[0].grasps", "ragged"),
    ([[["a", 2], [3, 4], [5, 6], [7, 8]]], "data[0].grasps", "ragged or non-numeric"),
    ([[[1, 2], [1, 2], [5, 6], [1, 2]]], "data[0].grasps[0]", "degenerate"),
    ([[10, 20], [10, 24], [18, 24], [18, 20]], "data[0].grasps", "shape (4, 2)"),  # one rectangle, not a list of them
    ({"p1": [1, 2]}, "data[0].grasps", "expected a list"),
])
def test_malformed_grasp_arrays(root, grasps, field, words):
    path = edit_record(root, 0, grasps=grasps)
    [p] = validate_ocid_vlg(root)
    assert p.path == path and p.field == field and words in p.message
    with pytest.raises(DataFormatError, match=field.replace("[", r"\[").replace("]", r"\]")):
        OCIDVLGDataset(root, "train")


def test_missing_and_malformed_fields(root):
    path = edit_record(root, 2, question=None, image_filename=f"{SEQ_A}/{IMG_A2}", answer="1")
    assert {(p.path, p.field) for p in validate_ocid_vlg(root)} == {
        (path, "data[2].question"), (path, "data[2].answer")}
    edit_record(root, 2, question="the can", answer=1)
    [p] = validate_ocid_vlg(root)
    assert (p.path, p.field) == (path, "data[2].image_filename") and "one comma" in p.message
    edit_record(root, 2, image_filename=f"../{SEQ_A},{IMG_A2}")
    [p] = validate_ocid_vlg(root)
    assert p.field == "data[2].image_filename"


def test_unknown_target_and_duplicate_sentence_ids(root):
    path = edit_record(root, 0, target="apple_9")
    edit_record(root, 2, question_index=1)
    assert sorted((p.path, p.field) for p in validate_ocid_vlg(root)) == [
        (path, "data[0].target"), (path, "data[2].question_index")]


def test_unknown_version_and_split(root):
    (root / "refer" / "foo").mkdir()
    (root / "refer" / "multiple" / "dev_expressions.json").write_text('{"data": []}')
    probs = validate_ocid_vlg(root)
    assert errors(probs) == []
    assert {(p.path.name, p.field) for p in probs} == {("foo", "version"), ("dev_expressions.json", "file")}
    [p] = validate_ocid_vlg(root, versions=["foo"])
    assert p.severity == "error" and p.field == "version" and "multiple, unique" in p.message
    [p] = validate_ocid_vlg(root, versions=["multiple"], splits=["dev"])
    assert p.severity == "error" and p.path.name == "dev_expressions.json" and p.field == "split"
    [p] = validate_ocid_vlg(root, versions=["novel-instances"], splits=["test"])
    assert p.path.name == "test_expressions.json" and p.field == "file" and p.message == "missing"


def test_malformed_json_and_top_level(root):
    train_file(root).write_text('{"data": [')
    [p] = validate_ocid_vlg(root)
    assert p.path == train_file(root) and p.field == "json" and "malformed JSON" in p.message
    train_file(root).write_text('[{"question": "x"}]')
    [p] = validate_ocid_vlg(root)
    assert p.path == train_file(root) and p.field == "data"


def test_an_eight_bit_depth_image(root):
    depth = root / SEQ_A / "depth" / IMG_A2
    Image.fromarray(np.zeros((48, 64), np.uint8)).save(depth)
    [p] = validate_ocid_vlg(root)
    assert p.path == depth and p.field == "mode" and "got L" in p.message
    with pytest.raises(DataFormatError, match=r"depth/.*: dtype/shape: expected a 2-D uint16 image \(mm\)"):
        OCIDVLGDataset(root, "train")[2]


def test_image_sizes_differ(root):
    mask = root / SEQ_A / "seg_mask_instances_combi" / IMG_A2
    Image.fromarray(np.ones((24, 32), np.uint8)).save(mask)
    [p] = validate_ocid_vlg(root)
    assert p.path == root / SEQ_A and p.field == IMG_A2 and "sizes (H, W) differ" in p.message


def test_raise_on_error_and_a_missing_root(tmp_path, root):
    edit_record(root, 0, answer=9)
    with pytest.raises(DataFormatError) as e:
        validate_ocid_vlg(root, raise_on_error=True)
    assert isinstance(e.value, InputError) and "data[0].answer" in str(e.value)
    [p] = validate_ocid_vlg(tmp_path / "none")
    assert p.field == "folder" and p.path.name == "refer"
    with pytest.raises(MissingInput, match="the OCID-VLG root"):
        OCIDVLGDataset(tmp_path / "none", "train")


def test_the_committed_fixture_is_what_the_generator_writes(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_realdata_fixtures", FIXTURE.parent / "make_realdata_fixtures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.make_ocid_vlg(tmp_path)
    made = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    kept = {p.relative_to(FIXTURE): p.read_bytes() for p in FIXTURE.rglob("*") if p.is_file()}
    assert sorted(made) == sorted(kept) and made == kept
