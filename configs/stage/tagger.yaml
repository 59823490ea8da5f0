# @package _global_
# Concept tagger from a sample of tagged training questions:
#   python train.py stage=tagger [datamodule.n_samples=500] [model.arch=gru] [model.text_model=minilm|distilbert-base-uncased] [trainer.max_epochs=4]
# Hyper-parameters: configs/model/tagger.yaml (model.*), configs/datamodule/questions.yaml (datamodule.*).
defaults:
  - override /model: tagger
  - override /datamodule: questions
  - _self_

stage_name: tagger
datamodule:
  n_samples: 500             # tagged training questions, uniform over families / templates
  manip_pairs: 100           # + this many manipulation pairs (python scripts/manip_pairs.py data=...): "... into the box" (0: none)
  batch_size: 8
  eval_batch_size: 4096      # questions per validation batch (predict_tags length-sorts within it)
trainer:
  max_epochs: 4              # 4 x 63 steps: ~90 s wall with the final evaluation on 2 loaded CPU cores (was 8 x 32, 490 s)
  check_val_every_n_epoch: ${trainer.max_epochs}   # evaluate the full splits once, at the end
  num_sanity_val_steps: 0
  log_every_n_steps: 5
monitor: val/f1
monitor_mode: max
