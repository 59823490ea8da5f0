defaults:
  - gpu
devices: auto
strategy: ddp
sync_batchnorm: true
