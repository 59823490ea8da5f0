# Mask R-CNN from scratch on the synthetic instance masks (configs/stage/detector.yaml).
_target_: nsman.models.lit_detector.LitDetector
backbone: resnet18         # resnet18 (CPU) | resnet50 (paper, maskrcnn_resnet50_fpn)
min_size: 240
max_size: 320
lr: 3.0e-4                 # AdamW, from scratch
