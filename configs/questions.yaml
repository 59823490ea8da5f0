# python scripts/generate_questions.py scenes=<dir | sampled:N> out=<file.jsonl> per_scene=66
# scenes: a directory holding <scene_id>/scene.json (e.g. data/synhots/scenes/train), or sampled:N
#         for N symbolic scenes from the layout sampler (no rendering).
# split:  train | val | gen_test; null = the scenes directory's name when it is one of those, else train.
#         gen_test questions each contain at least one held-out word (Table 12, red).
seed: 0
per_scene: 66          # 6 per family x 11 families
scenes: sampled:20
split: null
out: null             # null = <dataset>/questions/<split>.jsonl beside <dataset>/scenes/<split>, else data/questions/<split>.jsonl
progress: true
paraphrase: 0.4       # share of a train split's questions rephrased into everyday frames (nsman/questions/paraphrase.py); other splits never

defaults:
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  run:
    dir: .
  output_subdir: null
