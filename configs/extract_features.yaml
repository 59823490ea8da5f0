# python scripts/extract_features.py data=mini encoder=efficientnet_lite0 [segmentation=depth|gt|maskrcnn] [grasp=analytic|grconvnet|none]
# Writes data/<name>/features/<encoder>-<segmentation>/<split>.pt (format: nsman/data/features.py).
defaults:
  - _self_
  - data: mini
  - paths: default
  - hydra: default

task_name: extract_features
stage_name: ${encoder}-${segmentation}
dataset_dir: ${paths.dataset_dir}
splits: [train, val, gen_test]
encoder: efficientnet_lite0      # efficientnet_lite0 (offline ImageNet weights) | resnet50 (paper) | cnn
encoder_weights: null            # resnet50: local ImageNet state dict (.pth); else torchvision downloads it
crop_size: null                  # null: the encoder's default (128 for efficientnet_lite0, 64 for cnn, 112 for resnet50)
bf16: true                       # bf16 autocast on CPU (AMX): 2-4x faster
batch_size: 64
segmentation: depth              # gt | depth | maskrcnn
segmentation_params:
  depth: {}
  gt: {}
  maskrcnn: {ckpt: "${paths.ckpt_dir}/detector.ckpt", score_threshold: 0.5}
grasp: analytic                  # grconvnet (grasp_ckpt) | analytic | none
grasp_ckpt: ${paths.ckpt_dir}/grasp.ckpt
heightmap: {cell: 0.004, crop: 48}
threads: 1
limit: null                      # only the first N scenes per split (smoke runs)
progress: true
