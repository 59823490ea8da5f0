# @package _global_
# python train.py stage=grasp data=mini: GR-ConvNet on per-object heightmaps, analytic grasp maps as targets.
# Hyper-parameters: configs/model/grasp.yaml (model.*), configs/datamodule/heightmaps.yaml (datamodule.*).
defaults:
  - override /model: grasp
  - override /datamodule: heightmaps
  - _self_

stage_name: grasp
trainer:
  max_epochs: 15
  precision: 32-true        # bf16 autocast is slower for this net on CPU (measured 5.5 s vs 2.4 s per batch)
monitor: val/acc
monitor_mode: max
