# python eval.py task=<vqa|parser|perception|grounders|majority|freeform> data=mini [split=val|gen_test] [ckpt_path=...]
defaults:
  - _self_
  - data: mini
  - paths: default
  - hydra: default
  - task: vqa
  - parser: null           # null: the trained tagger + seq2seq (task.tagger_ckpt / task.parser_ckpt); llm: configs/parser/llm.yaml
  - grounder: null         # task=parser: clip | som replaces the SymbolicBackend's attribute grounding (Table 8)
  - model: null            # a baseline (san | rn | film | nsvqa): task=vqa scores it (nsman/eval/baselines.py)
  - optional experiment: null

task_name: eval
stage_name: ${task.name}
seed: 0
split: val
ckpt_path: null
