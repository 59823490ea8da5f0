# CNN-LSTM-SAN (clevr-iep's CNN+LSTM+SA; docs/baselines.md): python train.py stage=san
_target_: nsman.models.lit_holistic.LitHolistic
name: san                   # checkpoint <ckpt_dir>/san.ckpt; eval.py task=vqa model=san
title: CNN-LSTM-SAN
net:
  _target_: nsman.models.components.baselines.san.SAN
  _partial_: true           # the vocabulary sizes and the map's shape come from the training split
  embed: 300
  hidden: 128               # iep: 2-layer LSTM 256; CPU: 1 x 128 (BASELINES.md)
  rnn_layers: 1
  attention: 128            # iep: 512
  hops: 2
  classifier: [1024]
lr: 5.0e-4
weight_decay: 0.0
grad_clip: null
warmup_epochs: 0
num_threads: 1
