# @package _global_
# Holistic baseline san: python train.py stage=san data=mini [trainer.max_epochs=N] [datamodule.n_scenes=N]
# Hyper-parameters: configs/model/san.yaml (model.*), configs/datamodule/holistic.yaml (datamodule.*).
defaults:
  - override /model: san
  - override /datamodule: holistic
  - _self_

stage_name: san
trainer:
  max_epochs: 10
  num_sanity_val_steps: 0
  log_every_n_steps: 20
monitor: val/acc
monitor_mode: max
