# @package _global_
# Seq2seq parser from ground-truth programs: python train.py stage=parser [datamodule.n_samples=300] [trainer.max_epochs=60]
# Hyper-parameters: configs/model/parser.yaml (model.*), configs/datamodule/questions.yaml (datamodule.*).
defaults:
  - override /model: parser
  - override /datamodule: questions
  - _self_

stage_name: parser
datamodule:
  n_samples: 300             # training questions with programs, uniform over families / templates
trainer:
  max_epochs: 60
  check_val_every_n_epoch: ${trainer.max_epochs}   # evaluate the full splits once, at the end
  num_sanity_val_steps: 0
  log_every_n_steps: 5
monitor: val/acc
monitor_mode: max
