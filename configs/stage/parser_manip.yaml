# @package _global_
# The parser fine-tuned on manipulation instructions (the paper's "10 instruction-program pairs for 50 novel
# synthetic scenes"): python train.py stage=parser_manip data=mini [trainer.max_epochs=12]
# Needs the pairs: python scripts/manip_pairs.py data=mini (writes data/mini/manip/{train,held_out}.jsonl).
# Starts from reinforce.ckpt, else parser.ckpt; writes ${paths.ckpt_dir}/parser_manip.ckpt, a drop-in parser
# checkpoint (scripts/robot_trials.py reads it by default). Hyper-parameters: configs/model/parser_manip.yaml,
# configs/datamodule/manip_pairs.yaml.
defaults:
  - override /model: parser_manip
  - override /datamodule: manip_pairs
  - _self_

stage_name: parser_manip
trainer:
  max_epochs: 12
  check_val_every_n_epoch: ${trainer.max_epochs}   # evaluate once, at the end
  num_sanity_val_steps: 0
  log_every_n_steps: 5
monitor: manip/acc
monitor_mode: max
