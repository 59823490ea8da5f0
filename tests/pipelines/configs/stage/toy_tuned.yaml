# @package _global_
# A second toy stage that starts from the first one's checkpoint (so it depends on it).
defaults:
  - toy
  - _self_

stage_name: toy_tuned
init_from: ${paths.ckpt_dir}/toy.ckpt
trainer:
  max_epochs: 5
