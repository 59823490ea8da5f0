# @package _global_
stage_name: toy
toy:
  hidden: 8
module:
  _target_: tests.pipelines.toy_stage.ToyModule
  hidden: ${toy.hidden}
datamodule:
  _target_: tests.pipelines.toy_stage.ToyData
trainer:
  max_epochs: 30
  enable_progress_bar: false
monitor: val/loss
monitor_mode: min
