# @package _global_
# python train.py stage=detector data=mini: Mask R-CNN from scratch on the synthetic instance masks.
# CPU mini scale (minutes): resnet18-FPN backbone, a few epochs. The paper's setting on a GPU:
#   python train.py stage=detector data=synhots trainer=gpu detector.backbone=resnet50 trainer.max_epochs=30
stage_name: detector
detector:
  backbone: resnet18       # resnet18 (CPU) | resnet50 (paper, maskrcnn_resnet50_fpn)
  min_size: 240
  max_size: 320
  lr: 3.0e-4               # AdamW, from scratch
  threads: 2
  batch_size: 2
  limit_train: null
  limit_val: 10
module:
  _target_: nsman.models.lit_detector.LitDetector
  backbone: ${detector.backbone}
  min_size: ${detector.min_size}
  max_size: ${detector.max_size}
  lr: ${detector.lr}
datamodule:
  _target_: nsman.data.detector_data.DetectorDataModule
  dataset_dir: ${paths.dataset_dir}
  batch_size: ${detector.batch_size}
  limit_train: ${detector.limit_train}
  limit_val: ${detector.limit_val}
  threads: ${detector.threads}
trainer:
  max_epochs: 2
  gradient_clip_val: 5.0
  precision: 32-true        # measured: bf16 autocast is not faster for Mask R-CNN here (~4.5 s/step either way)
monitor: val/recall
monitor_mode: max
