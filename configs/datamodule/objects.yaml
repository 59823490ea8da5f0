# Matched detections of a feature cache with their ground-truth attributes (configs/stage/nsvqa_scene.yaml).
_target_: nsman.data.objects.ObjectAttributeDataModule
dataset_dir: ${paths.dataset_dir}
encoder: efficientnet_lite0   # the feature cache NS-MAN's grounders read: data/<name>/features/<encoder>-<segmentation>/
segmentation: depth
batch_size: 256
eval_splits: [val]
max_scenes: null              # training scenes (null: all)
