# Between mini and synhots: mini's generator settings, about 10x its scenes (2,000 + 400 + 400).
# Every scene depends only on (seed, split, index), so scenes 0-199 of train and 0-49 of val / gen_test
# are mini's (tests/test_configs.py checks the settings match).
#   python scripts/generate_data.py data=small
name: small
seed: 0
splits:
  train: 2000
  val: 400
  gen_test: 400
image:
  width: 320
  height: 240
n_objects: [4, 10]       # objects per scene, inclusive
crowded_fraction: 0.3    # share of crowded layouts (the rest scattered)
distractors: [1, 3]      # objects forced to share an attribute with an earlier pick
per_scene: 66            # questions per scene
paraphrase: 0.4         # share of the train questions rephrased into everyday frames (nsman/questions/paraphrase.py); val / gen_test never
