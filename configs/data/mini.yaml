# Small dataset for tests and quick experiments (a few minutes on 2 CPU cores).
name: mini
seed: 0
splits:
  train: 200
  val: 50
  gen_test: 50
image:
  width: 320
  height: 240
n_objects: [4, 10]       # objects per scene, inclusive
crowded_fraction: 0.3    # share of crowded layouts (the rest scattered)
distractors: [1, 3]      # objects forced to share an attribute with an earlier pick
per_scene: 66            # questions per scene (66 templates, 6 per task family)
paraphrase: 0.4         # share of the train questions rephrased into everyday frames (nsman/questions/paraphrase.py); val / gen_test never
