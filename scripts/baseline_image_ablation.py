"""Does a trained holistic baseline use the image? ``python scripts/baseline_image_ablation.py [data=mini] [split=val]``

Scores each trained holistic model (``checkpoints/<data>/{san,rn,film}.ckpt``) on the split's closed
questions twice: with each question's own image feature map, and with the map of another scene (a fixed
random permutation of the scenes, seed 0). The gap is what the model reads from the image; no gap means
it answers from the question alone.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsman.checkpoint import ConfigError, MissingInput, exit_on_input_error  # noqa: E402

MODELS = ("san", "rn", "film")


def parse_args(argv: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for a in argv:
        k, sep, v = a.partition("=")
        if not sep or k not in ("data", "split"):
            raise ConfigError(f"usage: python scripts/baseline_image_ablation.py [data=mini] [split=val]; got {a!r}")
        out[k] = v
    return out


def main(argv: list[str]) -> None:
    with exit_on_input_error():  # a bad argument, no checkpoint, a missing questions file: one line, exit 2
        run(argv)


def run(argv: list[str]) -> None:
    import torch

    from nsman.checkpoint import load_module
    from nsman.data.holistic import CLOSED_TASKS
    from nsman.data.image_features import ImageFeatures, ensure_image_features, load_image_features
    from nsman.dsl.answers import answers_match
    from nsman.scene.dataset import load_questions

    args = parse_args(argv)
    data, split = args.get("data", "mini"), args.get("split", "val")
    torch.set_num_threads(1)
    ckpt_dir = ROOT / "checkpoints" / data
    if not any((ckpt_dir / f"{m}.ckpt").is_file() for m in MODELS):  # nothing to score (printed three notes, exit 0)
        raise MissingInput(f"no holistic checkpoint: {ckpt_dir}/{{{','.join(MODELS)}}}.ckpt; train one first: "
                           f"python train.py stage=san data={data}")
    dataset = ROOT / "data" / data
    records = [r for r in load_questions(dataset, split) if r["task"] in CLOSED_TASKS]
    for name in MODELS:
        ckpt = ckpt_dir / f"{name}.ckpt"
        if not ckpt.is_file():
            print(f"{name}: no {ckpt} (python train.py stage={name} data={data})")
            continue
        module = load_module(ckpt)
        encoder = (module.run_config or {}).get("datamodule", {}).get("encoder", "efficientnet_lite0")
        own = load_image_features(ensure_image_features(dataset, encoder, [split])[split])
        perm = torch.randperm(len(own.scene_ids), generator=torch.Generator().manual_seed(0))
        other = ImageFeatures(own.meta, own.scene_ids, own.maps[perm])

        def acc(feats, module=module):
            pred = module.predict_answers(records, feats)
            return 100 * sum(answers_match(p, r["answer"]) for p, r in zip(pred, records)) / len(records)

        print(f"{name}: {split} closed accuracy {acc(own):.1f} with its own image, {acc(other):.1f} with another "
              f"scene's ({len(records)} questions)")


if __name__ == "__main__":
    main(sys.argv[1:])
