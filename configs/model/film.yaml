# CNN-GRU-FiLM (ethanjperez/film, scripts/train/film.sh; docs/baselines.md): python train.py stage=film
_target_: nsman.models.lit_holistic.LitHolistic
name: film
title: CNN-GRU-FiLM
net:
  _target_: nsman.models.components.baselines.film.FiLM
  _partial_: true
  pool: [8, 10]             # the 15 x 20 map average-pooled to 8 x 10 (CPU: 2.8x faster per step than 15 x 20)
  embed: 200
  gru: 512                  # film.sh: 4096 (57M of its 60M parameters); CPU: 512
  module_dim: 64            # film.sh: 128
  blocks: 4
  proj_dim: 256             # film.sh: 512
  fc_dim: 512               # film.sh: 1024
lr: 3.0e-4
weight_decay: 1.0e-5        # kept: without it FiLM overfits (ml-retrospectives #16)
grad_clip: null
warmup_epochs: 0
num_threads: 1
