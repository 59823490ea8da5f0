# @package _global_
# The holistic baselines on 10x mini's training scenes (docs/baselines.md, "Scale"): data=scale2k has
# mini's val / gen_test scenes and questions exactly (every scene depends only on (seed, split, index)),
# so its rows compare with Table 2 at mini.
#
#   python scripts/generate_data.py data=scale2k            # 2,000 + 50 + 50 scenes (~15 min on 2 cores)
#   python train.py experiment=holistic_scale2k              # the stages below, one after another
#   python eval.py task=vqa model=<san|film|rn> data=scale2k split=val
#
# Epochs are cut to fit a 2-core CPU session: SAN 4, FiLM 2, RN 2 epochs over 88k closed questions
# (1,385 steps of 64 an epoch) are 3.9x, 2.4x and 2.0x the optimiser steps of mini's 10 / 8 / 10 epochs.
defaults:
  - override /data: scale2k

stages:
  san:
    trainer: {max_epochs: 4}
  film:
    trainer: {max_epochs: 2}
  rn:
    trainer: {max_epochs: 2}

hydra:
  run:
    dir: outputs/${task_name}/holistic_scale2k/${now:%Y-%m-%d_%H-%M-%S}
