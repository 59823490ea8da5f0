# @package _global_
# The majority-answer baseline: python eval.py task=majority data=mini split=val|gen_test
# Per Table-2 column, the most frequent answer of that column's training questions (nsman/eval/baselines.py).
task:
  name: majority
  _target_: nsman.eval.baselines.run_majority
  train_split: train
  n_questions: null
