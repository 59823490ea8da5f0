model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  save_last: true
  save_top_k: 1
  monitor: ${oc.select:monitor,null}
  mode: ${oc.select:monitor_mode,max}
progress:
  _target_: lightning.pytorch.callbacks.RichProgressBar
  leave: true
