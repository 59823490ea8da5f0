# @package _global_
# python train.py stage=... debug=fast : one batch of train and val, no checkpoints written to ckpt_dir
trainer:
  fast_dev_run: true
