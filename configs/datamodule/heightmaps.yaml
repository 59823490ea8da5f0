# Per-object heightmaps with analytic grasp maps (configs/stage/grasp.yaml); cell and crop are the model's.
_target_: nsman.data.grasp_data.GraspDataModule
dataset_dir: ${paths.dataset_dir}
cell: ${model.cell}
crop: ${model.crop}
batch_size: 32
limit_train: null
limit_val: null
threads: 1
