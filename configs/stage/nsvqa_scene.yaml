# @package _global_
# NS-VQA scene parser: attribute classifiers over the cached detections (the grounders' features):
#   python train.py stage=nsvqa_scene data=mini [datamodule.segmentation=depth|gt]
# Hyper-parameters: configs/model/nsvqa_scene.yaml (model.*), configs/datamodule/objects.yaml (datamodule.*).
defaults:
  - override /model: nsvqa_scene
  - override /datamodule: objects
  - _self_

stage_name: nsvqa_scene
trainer:
  max_epochs: 30
  num_sanity_val_steps: 0
  log_every_n_steps: 10
monitor: val/acc
monitor_mode: max
