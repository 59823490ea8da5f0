# @package _global_
# Holistic baseline rn: python train.py stage=rn data=mini [trainer.max_epochs=N] [datamodule.n_scenes=N]
# Hyper-parameters: configs/model/rn.yaml (model.*), configs/datamodule/holistic.yaml (datamodule.*).
defaults:
  - override /model: rn
  - override /datamodule: holistic
  - _self_

stage_name: rn
trainer:
  max_epochs: 10
  num_sanity_val_steps: 0
  precision: bf16-mixed    # measured: 2x faster per step on this CPU (AMX) than 32-true
  log_every_n_steps: 20
monitor: val/acc
monitor_mode: max
