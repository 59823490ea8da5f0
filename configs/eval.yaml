# python eval.py task=<vqa|parser|perception|grounders|majority|freeform> data=mini [split=val|gen_test] [ckpt_path=...]
defaults:
  - _self_
  - data: mini
  - paths: default
  - hydra: default
  - task: vqa
  - model: null            # a baseline (san | rn | film | nsvqa): task=vqa scores it (nsman/eval/baselines.py)
  - optional experiment: null

task_name: eval
stage_name: ${task.name}
seed: 0
split: val
ckpt_path: null
