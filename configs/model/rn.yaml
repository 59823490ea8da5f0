# CNN-LSTM-RN (mesnico/RelationNetworks-CLEVR; docs/baselines.md): python train.py stage=rn
_target_: nsman.models.lit_holistic.LitHolistic
name: rn
title: CNN-LSTM-RN
net:
  _target_: nsman.models.components.baselines.rn.RN
  _partial_: true
  pool: [4, 4]              # objects: the 15 x 20 map average-pooled to 4 x 4 = 16 cells (256 ordered pairs); mesnico: 8 x 8
  object_dim: 24
  embed: 32
  hidden: 128
  g: [256, 256, 256, 256]
  f: [256, 256]
  dropout: 0.5
  reverse_question: true
lr: 5.0e-4
weight_decay: 1.0e-4
grad_clip: 50.0
warmup_epochs: 4            # linear warm-up from 0.1 x lr (mesnico: 5e-6 doubled every 20 epochs to 5e-4)
warmup_start: 0.1
num_threads: 1
