# @package _global_
# NS-VQA program generator fine-tuned with REINFORCE on question-answer pairs:
#   python train.py stage=nsvqa_reinforce [datamodule.n_samples=N] [trainer.max_epochs=N]
# Hyper-parameters: configs/model/nsvqa_reinforce.yaml (model.*), configs/datamodule/qa_pairs.yaml (datamodule.*).
defaults:
  - override /model: nsvqa_reinforce
  - override /datamodule: qa_pairs
  - _self_

stage_name: nsvqa_reinforce
trainer:
  max_epochs: 16             # NS-MAN reinforce: 3; NS-VQA starts from a far weaker parser (docs/baselines.md)
  num_sanity_val_steps: 0
  log_every_n_steps: 5
monitor: val/acc
monitor_mode: max
