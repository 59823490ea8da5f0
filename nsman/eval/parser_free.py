"""Parser-free referring: a grounder reads the whole expression and names one object (Table 8's
"- / CLIP + SAM" row), scored on a split's REF questions (Table 2's REF column: ref and grasp).

    acc = ref_accuracy(CLIPBackend(weights, dataset_dir=...), records, scenes)

``backend.ground(scene, text) -> object id`` (:meth:`nsman.models.clip_grounder.CLIPBackend.ground`:
the crop whose CLIP embedding best matches the text, over the scene's instance masks). A question is
right when that id is its gold target (a grasp's single target). The masks are the dataset's
ground-truth instance masks (``mask.png``), not SAM's: the row measures the referring, not the
segmentation.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from nsman.eval.question_types import column_of


def gold_object(answer: Any) -> int | None:
    """The referred object's id: a REF answer itself, a grasp's one target; None for anything else."""
    if isinstance(answer, bool):
        return None
    if isinstance(answer, int):
        return answer
    if isinstance(answer, dict) and answer.get("action") == "grasp" and len(answer.get("targets") or ()) == 1:
        return int(answer["targets"][0])
    return None


def ref_records(records: list[dict]) -> list[dict]:
    """The questions of Table 2's REF column whose gold answer is one object."""
    return [r for r in records if column_of(r["task"]) == "REF" and gold_object(r["answer"]) is not None]


def ref_accuracy(backend, records: list[dict], scenes: Mapping[str, Any], progress: bool = False) -> dict:
    """Accuracy (%) of ``backend.ground`` on the REF questions of ``records`` over their ``scenes``
    (scene id -> SceneGraph): {"n", "correct", "accuracy", "per_question": [(id, predicted, gold)]}."""
    refs = ref_records(records)
    items = ((r.get("id"), scenes[r["scene_id"]], r["question"], gold_object(r["answer"])) for r in refs)
    return grounding_accuracy(backend, items, len(refs), progress)


def ocid_accuracy(backend, dataset, limit: int | None = None, progress: bool = False) -> dict:
    """:func:`ref_accuracy` on OCID-VLG (an :class:`nsman.data.ocid_vlg.OCIDVLGDataset` read with rgb and masks):
    every expression over its image's instance masks (:func:`nsman.data.ocid_vlg.scene_of`), right when the named
    instance is the record's ``answer`` (with ground-truth masks, the paper's IoU > 0.5 is exactly that)."""
    from nsman.data.ocid_vlg import scene_of

    n = min(len(dataset), limit) if limit else len(dataset)

    def items():
        for i in range(n):
            sample = dataset[i]
            yield sample.record.question_index, scene_of(sample), sample.expression, sample.record.answer

    return grounding_accuracy(backend, items(), n, progress)


def grounding_accuracy(backend, items: Iterable[tuple[Any, Any, str, int]], n: int, progress: bool = False) -> dict:
    """The loop of both: ``items`` = (question id, scene, expression, gold object id), ``n`` of them."""
    if progress:
        from tqdm import tqdm

        items = tqdm(items, total=n, desc="parser-free REF", unit="q")
    rows, correct = [], 0
    for qid, scene, text, gold in items:
        pred = int(backend.ground(scene, text))
        correct += pred == gold
        rows.append((qid, pred, gold))
    return {"n": n, "correct": correct, "accuracy": 100.0 * correct / n if n else None, "per_question": rows}
