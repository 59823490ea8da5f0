"""A HOTS-layout root (real HOTS, or hots_sim's export) as one of our datasets, for Table 3's perception rows.

``python scripts/reproduce.py table=3 hots_root=<HOTS_v1>`` calls :func:`import_hots`, which reads the root with
:mod:`nsman.data.hots` (the one HOTS reader) and writes ``data/hots/``::

    meta.json                                         what was imported, from where, with which options
    scenes/train/<scene id>/scene.json                the HOTS "finetune" scenes (hots_splits: 22 of 108)
    scenes/val/<scene id>/scene.json                  the HOTS "test" scenes (86 of 108)
    features/<encoder>-gt/{train,val}.pt              the frozen visual features of every instance mask

so that the fine-tune runs (``train.py stage=grounders data=hots``) and the perception metrics read it as they read
hots_sim. The features are the visual encoder on :func:`nsman.perception.crops.masked_crops` of each instance mask,
the crops :class:`~nsman.perception.scene_encoder.SceneEncoder` makes for ``segmentation=gt``. What HOTS lacks is
left out, never made up: there is no depth camera model in the layout, so the boxes are the loader's image-plane
stand-ins (:func:`nsman.data.hots.image_plane_box`) and there are no grasps; there are no questions, so the
reasoning columns (REF / VQA) are not computed on it.

meta.json lists the scene ids per split under ``scene_ids`` (not the generator's ``splits`` counts: the HOTS names
are kept). An existing import is reused when meta.json records the same root and options; a different one is an error naming
both (delete ``data/hots`` or pass the recorded root).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import torch

from nsman.checkpoint import ConfigError
from nsman.data.features import FeatureCache, SceneFeatures, feature_cache_path, save_feature_cache
from nsman.data.format_problems import raise_on_errors
from nsman.data.hots import HOTSScenes, hots_root, validate_hots
from nsman.scene.dataset import load_meta
from nsman.scene.io import atomic_write_text, save_scene

FORMAT = "HOTS_v1 (nsman.data.hots)"
SPLIT_OF = {"train": "finetune", "val": "test"}  # our split -> the HOTS split it holds


def import_hots(root: str | Path, dataset_dir: str | Path, *, encoder: str = "efficientnet_lite0", seed: int = 0,
                id_source: str = "names", depth_unit: str = "mm", bf16: bool = True, batch_size: int = 64,
                log=print) -> dict[str, Any]:
    """Write (or reuse) the dataset of the module docstring; returns its meta.json. A root with format errors is
    a DataFormatError naming the first (``validate_hots``)."""
    from nsman.perception.crops import masked_crops
    from nsman.perception.encoders import make_encoder

    root, dataset_dir = hots_root(root).resolve(), Path(dataset_dir)
    options = {"seed": int(seed), "id_source": id_source, "depth_unit": depth_unit}
    meta = load_meta(dataset_dir) if (dataset_dir / "meta.json").is_file() else None  # a malformed one: named
    if meta is not None and (meta.get("imported_from") != str(root) or meta.get("options") != options):
        raise ConfigError(f"{dataset_dir}/meta.json: imported from {meta.get('imported_from')} with "
                          f"{meta.get('options')}, not {root} with {options}; delete {dataset_dir} to import again")
    if meta is None:  # every file checked before anything is written
        raise_on_errors(validate_hots(root, id_source=id_source, depth_unit=depth_unit))  # type: ignore[arg-type]
    splits = {ours: HOTSScenes(root, hots, seed=seed, id_source=id_source, depth_unit=depth_unit)  # type: ignore[arg-type]
              for ours, hots in SPLIT_OF.items()}
    todo = [s for s in splits if not feature_cache_path(dataset_dir, encoder, "gt", s).is_file()]
    if meta is not None and not todo:
        return meta
    enc = make_encoder(encoder, bf16=bf16)
    for split, scenes in splits.items():
        t0, rows, n_obj = time.perf_counter(), {}, 0
        for scene in scenes:
            if meta is None:
                save_scene(scene.graph, dataset_dir / "scenes" / split / scene.scene_id / "scene.json")
            if split in todo:
                visual = enc.encode(masked_crops(scene.rgb, scene.masks, enc.crop_size), batch_size)
                g = scene.graph
                rows[scene.scene_id] = SceneFeatures(
                    scene_id=scene.scene_id, object_ids=torch.as_tensor(g.ids, dtype=torch.long).reshape(len(g)),
                    visual=visual.float(), boxes=torch.as_tensor(g.boxes, dtype=torch.float32).reshape(len(g), 6))
                n_obj += len(g)
        if split in todo:
            cache = FeatureCache(meta={"encoder": encoder, "dim": enc.dim, "segmentation": "gt", "dataset": dataset_dir.name,
                                       "split": split, "crop": enc.crop_size, "grasp": "none", "bf16": bf16,
                                       "source": f"{FORMAT}: instance masks of {root}"}, scenes=rows)
            path = feature_cache_path(dataset_dir, encoder, "gt", split)
            save_feature_cache(cache, path)
            log(f"{split} ({SPLIT_OF[split]}): {len(rows)} scenes, {n_obj} objects -> {path} "
                f"({time.perf_counter() - t0:.1f} s)")
    if meta is None:
        meta = {"name": dataset_dir.name, "format": FORMAT, "imported_from": str(root), "options": options,
                "scene_ids": {s: list(v.scene_ids) for s, v in splits.items()}, "hots_splits": SPLIT_OF,
                "boxes": "image-plane stand-ins (nsman.data.hots.image_plane_box): HOTS has no camera model",
                "questions": None}
        atomic_write_text(dataset_dir / "meta.json", json.dumps(meta, indent=1) + "\n")
    return meta
