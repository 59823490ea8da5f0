# python train.py stage=<grounders|tagger|parser|reinforce|detector|grasp> [data=mini] [trainer=cpu|gpu|ddp] [logger=csv|wandb]
# Each stage config (configs/stage/*.yaml, package _global_) defines `module` and `datamodule` (both
# built with hydra.utils.instantiate) and its own parameters block (e.g. `tagger.n_samples`).
defaults:
  - _self_
  - data: mini
  - paths: default
  - trainer: cpu
  - logger: csv
  - callbacks: default
  - hydra: default
  - stage: grounders
  - optional experiment: null
  - optional debug: null

task_name: train
stage_name: ???          # set by the stage config
seed: 0
init_from: null          # checkpoint of an earlier stage to start from (stages hand over through config)
ckpt_path: null          # resume this stage from a Lightning checkpoint
test_after_fit: true     # run the datamodule's test/val split after fitting when it has one
