# @package _global_
# Curriculum stage 1: concept grounders (visual F^alpha, spatial F^R / F^H) on cached encoder features.
#   python train.py stage=grounders data=mini [grounders.encoder=efficientnet_lite0] [grounders.text_model=glove]
stage_name: grounders
grounders:
  encoder: efficientnet_lite0   # feature cache: data/<name>/features/<encoder>-<segmentation>/<split>.pt
  segmentation: depth           # depth (RGB-D alone, the default of scripts/extract_features.py) | gt | maskrcnn
  text_model: minilm            # minilm | distilbert-base-uncased (local cache only) | glove | hashing (tests)
  text_mode: contextual         # contextual | static (see text_models.embed_phrases)
  D_j: 256                      # joint embedding dimension of the visual grounders
  D_j_spatial: 128              # joint dimension of F^R / F^H
  gamma: 0.2                    # hinge margin, also the filter margin of Table 1
  lr: 0.001
  weight_decay: 0.0001
  word_augment: 0.5             # share of positives embedded by one random training word of their concept
  spatial_weight: 1.0
  # F^H input: delta (the paper's delta r_nmk = r_nm - r_nk; b_n cancels out of it, so "closer to m than to k"
  # is not a function of it: hyper F1 ~73% on mini) | delta_pair ([delta r_nmk ; r_nm]: ~92.5%) | delta_zeta
  # ([delta r_nmk ; r_nm ; zeta^H], zeta^H the appendix's hyper-relation tests on the boxes, as r_nm carries the
  # binary ones: 98.7%, what the tests give on the estimated boxes). With hyper_hidden > 0 F^H's Theta_1^H is a
  # GELU MLP. See docs/grounders.md.
  hyper_input: delta_zeta
  hyper_hidden: 128
  relation_hidden: 0            # >0: F^R's Theta_1 is a GELU MLP of this width (the paper: linear; docs/grounders.md)
  min_concept_positives: 0      # >0: also calibrate a filter floor per seen concept with this many positives
  memory_negatives: true        # also use every other seen concept of the memory as a negative concept
  batch_size: 128               # positive (object, concept) pairs per attribute per step
  scenes_per_batch: 8
  epochs: 30
  max_scenes: null
module:
  _target_: nsman.models.lit_grounders.LitGrounders
  text_model: ${grounders.text_model}
  text_mode: ${grounders.text_mode}
  joint_dim: ${grounders.D_j}
  spatial_dim: ${grounders.D_j_spatial}
  gamma: ${grounders.gamma}
  lr: ${grounders.lr}
  weight_decay: ${grounders.weight_decay}
  word_augment: ${grounders.word_augment}
  spatial_weight: ${grounders.spatial_weight}
  memory_negatives: ${grounders.memory_negatives}
  hyper_input: ${grounders.hyper_input}
  hyper_hidden: ${grounders.hyper_hidden}
  relation_hidden: ${grounders.relation_hidden}
  min_concept_positives: ${grounders.min_concept_positives}
datamodule:
  _target_: nsman.data.grounding.GroundingDataModule
  dataset_dir: ${paths.dataset_dir}
  encoder: ${grounders.encoder}
  segmentation: ${grounders.segmentation}
  batch_size: ${grounders.batch_size}
  scenes_per_batch: ${grounders.scenes_per_batch}
  seed: ${seed}
  max_scenes: ${grounders.max_scenes}
trainer:
  max_epochs: ${grounders.epochs}
  log_every_n_steps: 5
  num_sanity_val_steps: 0
monitor: val/acc
monitor_mode: max
