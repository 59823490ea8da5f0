root_dir: ${hydra:runtime.cwd}
data_dir: ${paths.root_dir}/data
dataset_dir: ${paths.data_dir}/${data.name}
ckpt_dir: ${paths.root_dir}/checkpoints/${data.name}   # stage checkpoints: <ckpt_dir>/<stage_name>.ckpt
output_dir: ${hydra:runtime.output_dir}
