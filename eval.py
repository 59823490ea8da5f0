"""Evaluate: ``python eval.py task=<vqa|parser|perception|grounders|majority|freeform> [data=mini] [split=val] [ckpt_path=...]``.

Thin Hydra entry point; the work is :func:`nsman.pipelines.evaluate.run`.

Garbage collection: an evaluation makes next to no cyclic garbage (all of ``eval.py data=mini split=val``
leaves 52k objects to the cyclic collector) while the collector's passes walk the objects of the loaded
models, configs and parses (0.9M at the end): at Python's default thresholds they cost ~4 s of that run,
and its pass at interpreter exit ~2 s more. So the youngest generation is collected every 100,000
allocations instead of 700 (peak memory ~0.1 GB higher on mini val), and what is left when the evaluation is done is frozen,
so that the exit pass skips it (the OS reclaims that memory).
"""

import gc

import hydra
from omegaconf import DictConfig


@hydra.main(config_path="configs", config_name="eval", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from nsman.pipelines.evaluate import run

    run(cfg)


if __name__ == "__main__":
    gc.set_threshold(100_000, 10, 10)
    main()
    gc.freeze()
