# python eval.py task=<vqa|perception|grounders> data=mini [split=val|gen_test] [ckpt_path=...]
defaults:
  - _self_
  - data: mini
  - paths: default
  - hydra: default
  - task: vqa
  - optional experiment: null

task_name: eval
stage_name: ${task.name}
seed: 0
split: val
ckpt_path: null
