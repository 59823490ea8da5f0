# @package _global_
# Holistic baseline film: python train.py stage=film data=mini [trainer.max_epochs=N] [datamodule.n_scenes=N]
# Hyper-parameters: configs/model/film.yaml (model.*), configs/datamodule/holistic.yaml (datamodule.*).
defaults:
  - override /model: film
  - override /datamodule: holistic
  - _self_

stage_name: film
trainer:
  max_epochs: 8
  num_sanity_val_steps: 0
  precision: bf16-mixed    # measured: 2x faster per step on this CPU (AMX) than 32-true
  log_every_n_steps: 20
monitor: val/acc
monitor_mode: max
