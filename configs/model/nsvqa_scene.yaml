# NS-VQA's attribute classifiers over our detections (configs/stage/nsvqa_scene.yaml; docs/baselines.md).
_target_: nsman.models.lit_nsvqa_scene.LitNSVQAScene
hidden: 256
dropout: 0.1
lr: 2.0e-3                  # NS-VQA attr_net: Adam 2e-3
weight_decay: 1.0e-4
num_threads: 1
