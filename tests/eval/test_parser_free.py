"""Parser-free referring (Table 8's '- / CLIP' row): the grounder names one object per REF question."""

import pytest

from nsman.eval.parser_free import gold_object, ref_accuracy, ref_records
from tests.models.test_clip_grounder import StandIn, backend_for, tiny_clip, toy  # noqa: F401 - fixture


def test_gold_object_of_ref_and_grasp_answers():
    assert gold_object(3) == 3
    assert gold_object({"action": "grasp", "targets": [5], "relation": None}) == 5
    assert gold_object(True) is None and gold_object("red") is None
    assert gold_object({"action": "sort", "targets": [1, 2], "relation": None}) is None


def test_ref_accuracy_over_the_ref_column(tiny_clip):  # noqa: F811
    scene, rgb, ids = toy()
    b = backend_for(tiny_clip, {scene.scene_id: (rgb, ids)})
    StandIn(b)  # deterministic encoders: an expression embeds as its concept word, a crop as its object's words
    sid = scene.scene_id
    records = [
        {"id": "q0", "scene_id": sid, "task": "ref", "question": "Where is the pepsi?", "answer": 4},
        {"id": "q1", "scene_id": sid, "task": "grasp", "question": "Grab the green bowl.",
         "answer": {"action": "grasp", "targets": [2], "relation": None}},
        {"id": "q2", "scene_id": sid, "task": "ref", "question": "Find the mug.", "answer": 2},  # the mug is 1
        {"id": "q3", "scene_id": sid, "task": "count", "question": "How many mugs are there?", "answer": 1},
    ]
    assert [r["id"] for r in ref_records(records)] == ["q0", "q1", "q2"]
    out = ref_accuracy(b, records, {sid: scene})
    assert out["n"] == 3 and out["correct"] == 2 and out["accuracy"] == pytest.approx(200 / 3)
    assert out["per_question"] == [("q0", 4, 4), ("q1", 2, 2), ("q2", 1, 2)]
    assert ref_accuracy(b, records[3:], {sid: scene})["accuracy"] is None  # no REF question: no accuracy


# ---------------------------------------------------------------------------------------------- OCID-VLG
OCID = __import__("pathlib").Path(__file__).resolve().parents[1] / "fixtures" / "ocid_vlg"


class Largest:
    """A stand-in grounder: names the object with the most pixels, and records what it was shown."""

    def __init__(self):
        self.seen = []

    def ground(self, scene, text):
        import numpy as np

        self.seen.append((scene, text))
        return max(scene.ids, key=lambda i: int((np.asarray(scene.masks) == i).sum()))


def test_ocid_accuracy_grounds_every_expression_over_its_instance_masks():
    import numpy as np
    from PIL import Image

    from nsman.data.ocid_vlg import OCIDVLGDataset
    from nsman.eval.parser_free import ocid_accuracy

    ds = OCIDVLGDataset(OCID, "train", "multiple", with_depth=False)
    b = Largest()
    out = ocid_accuracy(b, ds)
    assert out["n"] == len(ds) == len(b.seen) == 3
    for (scene, text), sample, (qid, pred, gold) in zip(b.seen, ds, out["per_question"]):
        inst = np.asarray(Image.open(sample.record.image_path(OCID, "mask")))
        ids = sorted(int(v) for v in np.unique(inst) if v > 0)
        assert list(scene.ids) == ids and text == sample.expression and scene.scene_id == sample.record.image_filename
        assert qid == sample.record.question_index and gold == sample.record.answer
        assert pred == max(ids, key=lambda i: int((inst == i).sum()))
        for o in scene.objects:  # the pixel box of each instance
            ys, xs = np.nonzero(inst == o.id)
            assert o.bbox2d == (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) and o.category == "?"
    assert out["correct"] == sum(p == g for _, p, g in out["per_question"])
    assert ocid_accuracy(b, ds, limit=1)["n"] == 1


def test_ocid_accuracy_with_a_real_clip_model_on_the_crops(tiny_clip):  # noqa: F811
    """The tiny random open_clip model through CLIPBackend: the crops come from the OCID scene's own rgb + masks."""
    from nsman.data.ocid_vlg import OCIDVLGDataset, scene_of
    from nsman.eval.parser_free import ocid_accuracy

    ds = OCIDVLGDataset(OCID, "train", "multiple", with_depth=False)
    b = backend_for(tiny_clip)
    out = ocid_accuracy(b, ds)
    assert out["n"] == 3 and 0.0 <= out["accuracy"] <= 100.0
    scenes = {s.record.image_filename: scene_of(s) for s in ds}  # one crop embedding per image and instance
    assert set(b._image_cache) == {(sid, i) for sid, sc in scenes.items() for i in sc.ids}
    for (_, pred, _), s in zip(out["per_question"], ds):  # the argmax of the crops' similarity to the expression
        sc = scenes[s.record.image_filename]
        assert pred == sc.ids[int(b.ref_scores(sc, s.expression).argmax())]
