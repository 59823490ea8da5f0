# @package _global_
# Language parser, executed on ground-truth scenes: python eval.py task=parser data=mini split=val|gen_test
task:
  name: parser
  _target_: nsman.eval.parser.run
  tagger_ckpt: ${paths.ckpt_dir}/tagger.ckpt
  parser_ckpt: ${paths.ckpt_dir}/parser.ckpt
  backend: ${oc.select:grounder,null}  # null: SymbolicBackend (GT perception); grounder=clip|som; or a _target_ config
  gt_tags_ablation: false   # also the "GT tags" row on val (always on for gen_test)
  n_questions: null         # evaluate the first N questions only (null: all)
  num_threads: 1
