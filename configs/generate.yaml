# python scripts/generate_data.py data=mini|small|scale2k|synhots|hots_sim [workers=2] [overwrite=true] [out_dir=...] [shard=i/n]
defaults:
  - data: mini
  - _self_

out_dir: data/${data.name}
workers: 2
overwrite: false     # true: delete out_dir first; false: resume (same config required)
progress: true
shard: null         # i/n: render only the scenes whose index is i mod n (resumable; the union is the unsharded run)
questions: true      # questions/<split>.jsonl through nsman.questions.generate, when it exists
render:
  shadows: true
  antialias: false
  settle_time: 0.6   # seconds of physics settling per scene

hydra:
  run:
    dir: outputs/generate/${data.name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
