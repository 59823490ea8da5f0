# SynHOTS (paper section 5): ~8k train + 1.6k val scenes, 66 questions per scene.
name: synhots
seed: 0
splits:
  train: 8000
  val: 1600
  gen_test: 1600
image:
  width: 320
  height: 240
n_objects: [4, 10]
crowded_fraction: 0.3
distractors: [1, 3]
per_scene: 66
paraphrase: 0.4         # share of the train questions rephrased into everyday frames (nsman/questions/paraphrase.py); val / gen_test never
