# @package _global_
# Parser fine-tuned end to end with REINFORCE on question-answer pairs only (grounders frozen):
#   python train.py stage=reinforce [datamodule.n_samples=8000] [trainer.max_epochs=3] [model.supervised_weight=0]
# Writes ${paths.ckpt_dir}/reinforce.ckpt, a drop-in parser checkpoint (eval.py task=vqa reads it by default).
# Hyper-parameters: configs/model/reinforce.yaml (model.*: the earlier stages' checkpoints too),
# configs/datamodule/qa_pairs.yaml (datamodule.*).
defaults:
  - override /model: reinforce
  - override /datamodule: qa_pairs
  - _self_

stage_name: reinforce
trainer:
  max_epochs: 3
  num_sanity_val_steps: 0
  log_every_n_steps: 5
monitor: val/acc
monitor_mode: max
