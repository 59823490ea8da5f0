# @package _global_
defaults:
  - override /model: toy
  - override /datamodule: toy
  - _self_

stage_name: toy
trainer:
  max_epochs: 30
  enable_progress_bar: false
monitor: val/loss
monitor_mode: min
