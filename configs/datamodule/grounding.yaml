# (object, concept) pairs over a cached feature file (configs/stage/grounders.yaml).
_target_: nsman.data.grounding.GroundingDataModule
dataset_dir: ${paths.dataset_dir}
encoder: efficientnet_lite0   # feature cache: data/<name>/features/<encoder>-<segmentation>/<split>.pt
segmentation: depth           # depth (RGB-D alone, the default of scripts/extract_features.py) | gt | maskrcnn
batch_size: 128               # positive (object, concept) pairs per attribute per step
scenes_per_batch: 8
seed: ${seed}
max_scenes: null
positives: traces             # traces: (object, concept) pairs of the questions' program traces | labels: every attribute
#                               label of the supervised objects (labelled crops: Table 3's fine-tuning, scripts/reproduce.py table=3)
per_instance: null            # k: supervise only k occurrences per catalogue instance, drawn with the seed (null: all)
