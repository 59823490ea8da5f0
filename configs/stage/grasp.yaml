# @package _global_
# python train.py stage=grasp data=mini: GR-ConvNet on per-object heightmaps, analytic grasp maps as targets.
stage_name: grasp
grasp:
  cell: 0.004
  crop: 48
  channels: 16             # the paper's GR-ConvNet uses 32; 16 trains 3x faster on CPU (0.44 s per batch of 32, 1 thread)
  threads: 1
  lr: 1.0e-3
  batch_size: 32
  limit_train: null
  limit_val: null
module:
  _target_: nsman.models.lit_grasp.LitGrasp
  channels: ${grasp.channels}
  lr: ${grasp.lr}
  cell: ${grasp.cell}
  crop: ${grasp.crop}
datamodule:
  _target_: nsman.data.grasp_data.GraspDataModule
  dataset_dir: ${paths.dataset_dir}
  cell: ${grasp.cell}
  crop: ${grasp.crop}
  batch_size: ${grasp.batch_size}
  limit_train: ${grasp.limit_train}
  limit_val: ${grasp.limit_val}
  threads: ${grasp.threads}
trainer:
  max_epochs: 15
  precision: 32-true        # bf16 autocast is slower for this net on CPU (measured 5.5 s vs 2.4 s per batch)
monitor: val/acc
monitor_mode: max
