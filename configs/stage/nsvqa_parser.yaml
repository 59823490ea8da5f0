# @package _global_
# NS-VQA program generator from ground-truth programs: python train.py stage=nsvqa_parser [datamodule.n_samples=300]
# Hyper-parameters: configs/model/nsvqa_parser.yaml (model.*), configs/datamodule/questions.yaml (datamodule.*).
defaults:
  - override /model: nsvqa_parser
  - override /datamodule: questions
  - _self_

stage_name: nsvqa_parser
datamodule:
  n_samples: 300             # the same 300 training programs as NS-MAN's parser stage
  batch_size: 64             # ns-vqa: batch 64
trainer:
  max_epochs: 200            # 5 steps per epoch: 1000 steps (ns-vqa README: 5000 iterations on 270 programs)
  check_val_every_n_epoch: ${trainer.max_epochs}
  num_sanity_val_steps: 0
  log_every_n_steps: 5
monitor: val/acc
monitor_mode: max
