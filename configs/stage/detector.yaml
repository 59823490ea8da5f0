# @package _global_
# python train.py stage=detector data=mini: Mask R-CNN from scratch on the synthetic instance masks.
# CPU mini scale (minutes): resnet18-FPN backbone, a few epochs. The paper's setting on a GPU:
#   python train.py stage=detector data=synhots trainer=gpu model.backbone=resnet50 trainer.max_epochs=30
# Hyper-parameters: configs/model/detector.yaml (model.*), configs/datamodule/detection.yaml (datamodule.*).
defaults:
  - override /model: detector
  - override /datamodule: detection
  - _self_

stage_name: detector
trainer:
  max_epochs: 2
  gradient_clip_val: 5.0
  precision: 32-true        # measured: bf16 autocast is not faster for Mask R-CNN here (~4.5 s/step either way)
monitor: val/recall
monitor_mode: max
