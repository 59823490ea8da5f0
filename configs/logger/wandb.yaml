# Runs offline unless told otherwise (logger.wandb.offline=false); sync later with `wandb sync`.
defaults:
  - csv
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: nsman
  name: ${stage_name}-${data.name}
  save_dir: ${paths.output_dir}
  offline: true
