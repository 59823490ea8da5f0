# @package _global_
# Curriculum stage 1: concept grounders (visual F^alpha, spatial F^R / F^H) on cached encoder features.
#   python train.py stage=grounders data=mini [datamodule.encoder=efficientnet_lite0] [datamodule.segmentation=depth|gt|maskrcnn] [model.text_model=glove]
# Hyper-parameters: configs/model/grounders.yaml (model.*), configs/datamodule/grounding.yaml (datamodule.*).
defaults:
  - override /model: grounders
  - override /datamodule: grounding
  - _self_

stage_name: grounders
trainer:
  max_epochs: 30
  log_every_n_steps: 5
  num_sanity_val_steps: 0
monitor: val/acc
monitor_mode: max
