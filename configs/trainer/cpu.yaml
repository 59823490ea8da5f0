_target_: lightning.pytorch.Trainer
accelerator: cpu
devices: 1
max_epochs: 10
precision: 32-true          # bf16-mixed helps CNN stages on this CPU (AMX); stages may override
log_every_n_steps: 10
default_root_dir: ${paths.output_dir}
enable_model_summary: false
deterministic: false
