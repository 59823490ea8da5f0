# One stage:        python train.py stage=<grounders|tagger|parser|reinforce|detector|grasp> [data=mini] [trainer=cpu|gpu|ddp] [logger=csv|wandb]
# A paper-table row: python train.py experiment=<table2_nsman|...> (configs/experiment/: its stages in order)
# A stage (configs/stage/*.yaml, package _global_) is a composition: it picks the `model` (configs/model/,
# the LightningModule's _target_ next to its hyper-parameters) and the `datamodule` (configs/datamodule/),
# and sets the trainer's epochs and the metric to monitor. Override any value where it lives:
# model.lr=..., datamodule.n_samples=..., trainer.max_epochs=... . `data` names the dataset (data/<name>/).
defaults:
  - _self_
  - data: mini
  - paths: default
  - trainer: cpu
  - logger: csv
  - callbacks: default
  - hydra: default
  - model: null            # set by the stage
  - datamodule: null       # set by the stage
  - stage: grounders
  - optional experiment: null
  - optional debug: null

task_name: train
stage_name: ???          # set by the stage config
seed: 0
init_from: null          # checkpoint of an earlier stage to start from (stages hand over through config)
ckpt_path: null          # resume this stage from a Lightning checkpoint
test_after_fit: true     # run the datamodule's test/val split after fitting when it has one
stages: null             # set by an experiment: {stage: {its overrides}} trained in order (nsman/pipelines/train.py)
rerun: false             # with stages: also retrain a stage whose checkpoint exists with the same settings
