"""The HOTS loader on the tiny tree of tests/fixtures/hots (built by tests/fixtures/make_realdata_fixtures.py),
and the validator on corrupted copies of it: every problem names the file and the field."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from nsman.checkpoint import ConfigError, InputError, MissingInput
from nsman.data.format_problems import DataFormatError, errors
from nsman.data.hots import (
    HOTSScenes,
    hots_object_crops,
    hots_scene_ids,
    hots_splits,
    image_plane_box,
    load_hots_scene,
    validate_hots,
)
from nsman.domain.catalogue import hots
from nsman.scene.io import scene_from_dict, scene_to_dict

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "hots"
KITCHEN, OFFICE, TABLE = "kitchen_1_top_raw_0", "office_2_top_raw_0", "table_3_top_raw_1"


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """A writable copy of the fixture; returns its ``HOTS_v1/scene`` folder (the root is two levels up)."""
    shutil.copytree(FIXTURE, tmp_path / "hots")
    return tmp_path / "hots" / "HOTS_v1" / "scene"


def root_of(scene: Path) -> Path:
    return scene.parent.parent


def cls_path(scene: Path, sid: str) -> Path:
    return scene / "SemanticSegmentation" / "SegmentationClass" / f"{sid}.npy"


def inst_path(scene: Path, sid: str) -> Path:
    return scene / "InstanceSegmentation" / "SegmentationObject" / f"{sid}.npy"


def only(problems, severity="error"):
    return [p for p in problems if p.severity == severity]


# ---------------------------------------------------------------------------------------- loading
def test_the_fixture_is_clean():
    assert validate_hots(FIXTURE) == []


def test_scene_ids_and_object_counts():
    assert hots_scene_ids(FIXTURE) == [KITCHEN, OFFICE, TABLE]
    counts = {s: len(load_hots_scene(FIXTURE, s).graph) for s in hots_scene_ids(FIXTURE)}
    assert counts == {KITCHEN: 4, OFFICE: 3, TABLE: 3}


def test_same_class_instances_stay_apart():
    s = load_hots_scene(FIXTURE, KITCHEN)
    cans = [o for o in s.graph.objects if o.instance == "can_coke"]
    assert [o.id for o in cans] == [1, 2]
    assert [o.bbox2d for o in cans] == [(5.0, 10.0, 15.0, 25.0), (20.0, 10.0, 30.0, 25.0)]
    assert s.masks.shape == (4, 48, 64) and s.masks.dtype == bool
    assert s.masks[0].sum() == 150 and s.masks[1].sum() == 150 and not (s.masks[0] & s.masks[1]).any()
    assert s.class_ids == (8, 8, 6, 1)  # can_coke, can_coke, bowl, apple: catalogue rows


def test_boxes_come_from_the_instance_mask_and_match_the_voc_boxes():
    s = load_hots_scene(FIXTURE, KITCHEN)
    bowl = s.graph.objects[2]
    assert bowl.instance == "bowl" and bowl.bbox2d == (36.0, 6.0, 55.0, 19.0)  # the ellipse's extent, x1/y1 exclusive
    assert s.xml_boxes[2] == (36.0, 6.0, 54.0, 18.0)  # the VOC file's inclusive xmax/ymax, within tolerance
    assert s.problems == ()
    np.testing.assert_allclose(bowl.box, image_plane_box(bowl.bbox2d, 64, 48))
    np.testing.assert_allclose(s.graph.objects[0].box, (-0.34375, 1 - 17.5 / 48, 0.05, 10 / 64, 15 / 48, 0.1))


def test_attributes_come_from_the_catalogue_and_the_optional_scene_graph_json():
    k = {o.id: o for o in load_hots_scene(FIXTURE, KITCHEN).graph.objects}
    assert (k[1].category, k[1].color, k[1].material) == ("soda_can", "red", "aluminium")
    assert (k[3].category, k[3].color, k[3].material) == ("bowl", "white", "ceramic")
    t = {o.instance: o for o in load_hots_scene(FIXTURE, TABLE).graph.objects}
    assert (t["book_blue"].category, t["book_blue"].color, t["book_blue"].material) == ("book", "blue", "paper")
    assert hots()["pear"].color == "green"
    assert (t["pear"].color, t["pear"].material) == ("yellow", "organic")  # SceneGraphs/<s>.json overrides colour only


def test_a_loaded_scene_is_a_valid_scene_graph():
    g = load_hots_scene(FIXTURE, OFFICE).graph
    assert scene_from_dict(scene_to_dict(g), "hots") == g
    assert g.relations.shape[1:] == (3, 3)


def test_catalogue_ids_give_the_same_instances_as_class_names():
    a = load_hots_scene(FIXTURE, OFFICE)
    b = load_hots_scene(FIXTURE, OFFICE, id_source="catalogue")
    assert [o.instance for o in a.graph.objects] == [o.instance for o in b.graph.objects] == \
        ["keyboard", "mouse_black", "marker_red"]


def test_depth_is_read_in_millimetres_by_default():
    s = load_hots_scene(FIXTURE, KITCHEN)
    assert s.depth is not None and s.depth.dtype == np.float32
    assert s.depth[0, 0] == pytest.approx(0.8) and s.depth[34, 44] == pytest.approx(0.73)  # background, apple
    assert load_hots_scene(FIXTURE, TABLE).depth is None  # no Depth/<s>.npy


def test_depth_in_metres_is_a_parameter_and_a_wrong_unit_is_reported():
    s = load_hots_scene(FIXTURE, KITCHEN, depth_unit="m")
    assert s.depth is not None and s.depth[0, 0] == pytest.approx(800.0)
    [p] = s.problems
    assert p.path.name == f"{KITCHEN}.npy" and p.path.parent.name == "Depth" and p.field == "values"
    assert "depth_unit='m'" in p.message and p.severity == "warning"


def test_splits_follow_the_paper_counts_deterministically():
    ids = [f"{kind}_{i}_top_raw_{j}" for kind, n in (("table", 30), ("kitchen", 30), ("office", 24), ("mix", 24))
           for i in range(n // 6) for j in range(6)]
    assert len(ids) == 108
    sp = hots_splits(ids)
    assert len(sp["finetune"]) == 22 and len(sp["test"]) == 86
    assert set(sp["finetune"]).isdisjoint(sp["test"]) and sorted(sp["finetune"] + sp["test"]) == sorted(ids)
    per_kind = {k: sum(s.startswith(k + "_") for s in sp["finetune"]) for k in ("table", "kitchen", "office", "mix")}
    assert per_kind == {"table": 6, "kitchen": 6, "office": 5, "mix": 5}  # 22 * 30/108 = 6.1, 22 * 24/108 = 4.9
    assert hots_splits(list(reversed(ids))) == sp
    assert hots_splits(ids, seed=1)["finetune"] != sp["finetune"]


def test_fixture_splits_and_the_split_sequence():
    assert hots_splits(hots_scene_ids(FIXTURE)) == {
        "finetune": [KITCHEN], "test": [OFFICE, TABLE], "all": [KITCHEN, OFFICE, TABLE]}
    test = HOTSScenes(FIXTURE, "test")
    assert len(test) == 2 and [s.scene_id for s in test] == [OFFICE, TABLE]
    with pytest.raises(ConfigError, match="split: 'val'"):
        HOTSScenes(FIXTURE, "val")


def test_object_crops():
    crops = hots_object_crops(FIXTURE)
    assert {k: [(c.instance, c.path.name) for c in v] for k, v in crops.items()} == {
        "train": [("apple", "0.png"), ("apple", "1.png"), ("can_coke", "0.png")], "test": [("apple", "0.png")]}


def test_bad_options_and_a_missing_root(tmp_path):
    with pytest.raises(ConfigError, match="depth_unit: 'cm'"):
        load_hots_scene(FIXTURE, KITCHEN, depth_unit="cm")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="id_source"):
        load_hots_scene(FIXTURE, KITCHEN, id_source="ids")  # type: ignore[arg-type]
    with pytest.raises(MissingInput, match="no HOTS tree"):
        load_hots_scene(tmp_path, KITCHEN)
    with pytest.raises(MissingInput, match=r"RGB/nope.png: no such HOTS scene"):
        load_hots_scene(FIXTURE, "nope")
    [p] = validate_hots(tmp_path)
    assert p.path == tmp_path and p.field == "folder"


# ---------------------------------------------------------------------------------------- validator
def test_missing_rgb_for_an_annotation(tree):
    (tree / "RGB" / f"{OFFICE}.png").unlink()
    bad = only(validate_hots(root_of(tree)))
    assert {(p.path.relative_to(tree).as_posix(), p.field) for p in bad} == {
        (f"SemanticSegmentation/SegmentationClass/{OFFICE}.npy", "file"),
        (f"InstanceSegmentation/SegmentationObject/{OFFICE}.npy", "file"),
        (f"ObjectDetection/Annotations/{OFFICE}.xml", "file"),
        (f"Depth/{OFFICE}.npy", "file"),
    }
    assert all(f"RGB/{OFFICE}.png is missing" in p.message for p in bad)
    with pytest.raises(DataFormatError, match=rf"RGB/{OFFICE}.png: file: missing"):
        load_hots_scene(root_of(tree), OFFICE)


def test_npy_shape_differs_from_the_image(tree):
    np.save(cls_path(tree, KITCHEN), np.zeros((47, 64), np.int32))
    [p] = only(validate_hots(root_of(tree)))
    assert p.path == cls_path(tree, KITCHEN) and p.field == "shape" and "(47, 64)" in p.message
    with pytest.raises(DataFormatError, match=rf"SegmentationClass/{KITCHEN}.npy: shape: \(47, 64\) differs"):
        load_hots_scene(root_of(tree), KITCHEN)


def test_a_non_integer_map(tree):
    np.save(inst_path(tree, OFFICE), np.zeros((48, 64), np.float32))
    [p] = only(validate_hots(root_of(tree)))
    assert p.path == inst_path(tree, OFFICE) and p.field == "dtype/shape" and "float32" in p.message


def test_class_id_outside_the_catalogue(tree):
    cls = np.load(cls_path(tree, KITCHEN))
    cls[cls == 1] = 47  # the apple
    np.save(cls_path(tree, KITCHEN), cls)
    [p] = only(validate_hots(root_of(tree)))
    assert p.path == cls_path(tree, KITCHEN) and p.field == "instance 4" and "class id 47 is outside 1..46" in p.message
    with pytest.raises(DataFormatError, match=r"instance 4: class id 47 is outside 1..46"):
        load_hots_scene(root_of(tree), KITCHEN)


def test_class_id_not_in_class_names(tree):
    names = tree / "ObjectDetection" / "class_names.txt"
    names.write_text("\n".join(names.read_text().splitlines()[:11]))  # background + ids 1..10
    bad = only(validate_hots(root_of(tree)))
    assert {(p.path.name, p.field) for p in bad} == {(f"{OFFICE}.npy", "instance 1"), (f"{OFFICE}.npy", "instance 2"),
                                                      (f"{OFFICE}.npy", "instance 3"), (f"{TABLE}.npy", "instance 2")}
    assert all("not in class_names.txt" in p.message for p in bad)
    assert len(load_hots_scene(root_of(tree), OFFICE, id_source="catalogue").graph) == 3  # ids read as catalogue rows


def test_a_class_name_that_is_not_in_the_catalogue(tree):
    names = tree / "ObjectDetection" / "class_names.txt"
    lines = names.read_text().splitlines()
    lines[6] = "salad_bowl"  # class id 6 (bowl)
    names.write_text("\n".join(lines))
    probs = validate_hots(root_of(tree))
    [warn] = only(probs, "warning")
    assert warn.path == names and warn.field == "line 7" and "not a HOTS catalogue instance" in warn.message
    [err] = errors(probs)
    assert err.path == cls_path(tree, KITCHEN) and err.field == "instance 3" and "'salad_bowl'" in err.message


def test_class_names_out_of_catalogue_order_is_reported_and_names_win(tree):
    names = tree / "ObjectDetection" / "class_names.txt"
    lines = names.read_text().splitlines()
    lines[1], lines[2] = lines[2], lines[1]  # apple <-> banana
    names.write_text("\n".join(lines))
    probs = validate_hots(root_of(tree))
    assert errors(probs) == []
    assert {(p.field, p.message) for p in probs if p.path == names} == {
        ("line 2", "'banana' is class id 1 here but catalogue ID 2"),
        ("line 3", "'apple' is class id 2 here but catalogue ID 1")}
    xml = tree / "ObjectDetection" / "Annotations" / f"{KITCHEN}.xml"  # the VOC names disagree with class_names.txt
    assert ("object", "no <object> named 'banana' for instance 4") in {(p.field, p.message) for p in probs
                                                                       if p.path == xml}
    by_names = load_hots_scene(root_of(tree), KITCHEN).graph.objects[3]
    by_ids = load_hots_scene(root_of(tree), KITCHEN, id_source="catalogue").graph.objects[3]
    assert (by_names.instance, by_ids.instance) == ("banana", "apple")


def test_class_names_without_a_background_line(tree):
    names = tree / "ObjectDetection" / "class_names.txt"
    names.write_text("\n".join(names.read_text().splitlines()[1:]))
    probs = validate_hots(root_of(tree))
    [p] = probs
    assert p.path == names and p.field == "line 1" and p.severity == "warning" and "read as class id 1" in p.message
    assert [o.instance for o in load_hots_scene(root_of(tree), KITCHEN).graph.objects] == \
        ["can_coke", "can_coke", "bowl", "apple"]


def test_missing_class_names(tree):
    (tree / "ObjectDetection" / "class_names.txt").unlink()
    with pytest.raises(DataFormatError, match=r"ObjectDetection/class_names.txt: file: missing"):
        load_hots_scene(root_of(tree), KITCHEN)
    assert len(load_hots_scene(root_of(tree), KITCHEN, id_source="catalogue").graph) == 4
    assert errors(validate_hots(root_of(tree), id_source="catalogue")) == []


def test_an_empty_instance_map(tree):
    np.save(inst_path(tree, TABLE), np.zeros((48, 64), np.uint8))
    bad = only(validate_hots(root_of(tree)))
    assert [(p.path, p.field) for p in bad] == [(inst_path(tree, TABLE), "instances")]
    assert "no object instances" in bad[0].message


def test_an_instance_without_class_pixels_and_a_tiny_instance(tree):
    inst = np.load(inst_path(tree, OFFICE))
    inst[0, 0] = 9  # a 1-pixel instance on the background
    np.save(inst_path(tree, OFFICE), inst)
    probs = validate_hots(root_of(tree))
    [err] = errors(probs)
    assert err.path == cls_path(tree, OFFICE) and err.field == "instance 9" and "no class pixels" in err.message
    assert any(p.path == inst_path(tree, OFFICE) and p.field == "instance 9" and "only 1 pixels" in p.message
               for p in only(probs, "warning"))


def test_unreadable_and_malformed_xml(tree):
    xml = tree / "ObjectDetection" / "Annotations" / f"{KITCHEN}.xml"
    xml.write_text("<annotation><object><name>bowl</name>")
    [p] = only(validate_hots(root_of(tree)))
    assert p.path == xml and p.field == "xml" and "unreadable" in p.message
    xml.write_text("<annotation><object><name>bowl</name><bndbox><xmin>a</xmin></bndbox></object></annotation>")
    [p] = only(validate_hots(root_of(tree)))
    assert p.path == xml and p.field == "object[0].bndbox.xmin"


def test_voc_box_disagreement_is_a_warning_naming_the_object(tree):
    xml = tree / "ObjectDetection" / "Annotations" / f"{KITCHEN}.xml"
    xml.write_text(xml.read_text().replace("<xmin>36</xmin>", "<xmin>30</xmin>"))  # the bowl, object[1] (reversed order)
    s = load_hots_scene(root_of(tree), KITCHEN)  # loads: a warning
    [p] = s.problems
    assert p.path == xml and p.field == "object[1].bndbox" and p.severity == "warning"
    assert "instance 3 (bowl)" in p.message and "by 6.0 px" in p.message
    assert load_hots_scene(root_of(tree), KITCHEN, box_tolerance=7).problems == ()


def test_a_voc_object_without_an_instance(tree):
    xml = tree / "ObjectDetection" / "Annotations" / f"{TABLE}.xml"
    xml.write_text(xml.read_text().replace("<name>pear</name>", "<name>lemon</name>"))
    probs = {(p.field, p.message) for p in validate_hots(root_of(tree)) if p.path == xml}
    assert probs == {("object", "no <object> named 'pear' for instance 2"),
                     ("object[1]", "'lemon' matches no instance of SegmentationObject")}


def test_xml_size_differs_from_the_image(tree):
    xml = tree / "ObjectDetection" / "Annotations" / f"{OFFICE}.xml"
    xml.write_text(xml.read_text().replace("<width>64</width>", "<width>640</width>"))
    [p] = only(validate_hots(root_of(tree)))
    assert p.path == xml and p.field == "size"


def test_non_png_files_are_ignored_and_reported(tree):
    (tree / "RGB" / "Thumbs.db").write_bytes(b"\0")
    (tree / "RGB" / f"{KITCHEN}.jpg").write_bytes(b"\0")
    assert hots_scene_ids(root_of(tree)) == [KITCHEN, OFFICE, TABLE]
    probs = validate_hots(root_of(tree))
    assert errors(probs) == []
    assert sorted(p.path.name for p in probs) == ["Thumbs.db", f"{KITCHEN}.jpg"]
    assert all(p.field == "file" and "ignored" in p.message for p in probs)


def test_attribute_json_naming_an_unknown_instance(tree):
    attrs = tree / "SceneGraphs" / f"{TABLE}.json"
    attrs.write_text('{"objects": [{"id": 7, "color": "yellow"}, {"id": 1, "colour": "green"}]}')
    probs = validate_hots(root_of(tree))
    assert [(p.path, p.field, p.severity) for p in probs] == [
        (attrs, "objects[0].id", "error"), (attrs, "objects[1].colour", "warning")]
    attrs.write_text('{"objects": [{"id": 2, "color": "yelow"}]}')
    [p] = validate_hots(root_of(tree))
    assert p.path == attrs and p.field == "objects[0].color" and "'yelow' is not a known color" in p.message
    attrs.write_text('{"objects": [')
    [p] = validate_hots(root_of(tree))
    assert p.path == attrs and p.field == "json" and "malformed JSON" in p.message


def test_unknown_crop_class_folder(tree):
    (root_of(tree) / "HOTS_v1" / "object" / "train" / "spork").mkdir()
    [p] = validate_hots(root_of(tree))
    assert p.path.name == "spork" and p.field == "class folder"
    with pytest.raises(DataFormatError, match="spork: class folder"):
        hots_object_crops(root_of(tree))


def test_raise_on_error_lists_every_error_and_is_an_input_error(tree):
    np.save(cls_path(tree, KITCHEN), np.zeros((47, 64), np.int32))
    np.save(inst_path(tree, TABLE), np.zeros((48, 64), np.uint8))
    with pytest.raises(DataFormatError) as e:
        validate_hots(root_of(tree), raise_on_error=True)
    assert isinstance(e.value, InputError) and len(e.value.problems) == 2
    assert f"{KITCHEN}.npy: shape" in str(e.value) and f"{TABLE}.npy: instances" in str(e.value)


def test_the_majority_class_under_an_instance_wins_and_a_mix_is_reported(tree):
    cls = np.load(cls_path(tree, KITCHEN))
    cls[30:33, 40:48] = 2  # 24 of the apple's 64 pixels say banana
    np.save(cls_path(tree, KITCHEN), cls)
    s = load_hots_scene(root_of(tree), KITCHEN)
    assert s.graph.objects[3].instance == "apple" and s.class_ids[3] == 1
    [p] = s.problems
    assert p.path == cls_path(tree, KITCHEN) and p.field == "instance 4" and "{1: 40, 2: 24}" in p.message


def load_generator():
    import importlib.util

    path = FIXTURE.parent / "make_realdata_fixtures.py"
    spec = importlib.util.spec_from_file_location("make_realdata_fixtures", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_committed_fixture_is_what_the_generator_writes(tmp_path):
    load_generator().make_hots(tmp_path)
    made = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    kept = {p.relative_to(FIXTURE): p.read_bytes() for p in FIXTURE.rglob("*") if p.is_file()}
    assert sorted(made) == sorted(kept) and made == kept
