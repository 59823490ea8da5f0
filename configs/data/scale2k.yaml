# mini scaled up in training scenes only, for the data-hungry holistic baselines (docs/baselines.md):
# every scene depends only on (seed, split, index), so val / gen_test (and train scenes 0-199) are
# exactly mini's and accuracies compare across the two datasets.
#   python scripts/generate_data.py data=scale2k
name: scale2k
seed: 0
splits:
  train: 2000
  val: 50
  gen_test: 50
image:
  width: 320
  height: 240
n_objects: [4, 10]       # objects per scene, inclusive
crowded_fraction: 0.3    # share of crowded layouts (the rest scattered)
distractors: [1, 3]      # objects forced to share an attribute with an earlier pick
per_scene: 66            # questions per scene
paraphrase: 0.4         # share of the train questions rephrased into everyday frames (nsman/questions/paraphrase.py); val / gen_test never
