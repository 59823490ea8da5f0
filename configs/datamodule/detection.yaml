# RGB images with instance masks and boxes (configs/stage/detector.yaml).
_target_: nsman.data.detector_data.DetectorDataModule
dataset_dir: ${paths.dataset_dir}
batch_size: 2
limit_train: null
limit_val: 10
threads: 2
