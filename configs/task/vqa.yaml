# @package _global_
# The whole model: python eval.py data=mini split=val|gen_test [task.parser_ckpt=...] [task.n_questions=N]
# Full neural pipeline (parsed programs on the NeuralBackend over cached detections), Table 2 by
# column; on gen_test also Table 4 with the ablations "GT perception" and "GT perception + GT tags".
task:
  name: vqa
  _target_: nsman.eval.vqa.run
  tagger_ckpt: ${paths.ckpt_dir}/tagger.ckpt
  tag_cache: true           # the tagger's tags of the split's questions kept beside its checkpoint (nsman/models/tag_cache.py)
  parser_ckpt: ${paths.ckpt_dir}/reinforce.ckpt     # python train.py stage=reinforce; or ${paths.ckpt_dir}/parser.ckpt
  grounders_ckpt: ${paths.ckpt_dir}/grounders.ckpt
  encoder: null             # null: the encoder / segmentation the grounders were trained on
  segmentation: null
  use_floor: true           # NeuralBackend filter with the calibrated similarity floor
  relax_unique: true        # unique takes a near-miss of an empty set / a clear leader of an ambiguous one (docs/grounders.md)
  unseen: snap              # a word the grounders do not know: its nearest concept, and each of its `readings` nearest
                            # in turn until the program executes (snap); embed: the word's own text embedding, one reading
  readings: 3               # nearest concepts tried per unknown word (1: the nearest only; nsman/models/neural_backend.py)
  n_best: 4                 # >1: beam search of this width; the first program that executes without a Failure answers
  prior_weight: null         # the program prior's weight in the beam (null: the parser checkpoint's, 2; 0: off)
  prior_candidates: null     # programs of the nearest training examples added to the beam, scored by the seq2seq (null: the checkpoint's; 0: none)
  prior_gate: null           # a beam whose best program is at least this probable is left as decoded (null: the checkpoint's; 1: never)
  gt_tags_ablation: false   # also the "GT perception + GT tags" row on val (always on gen_test)
  n_questions: null         # evaluate the first N questions only (null: all)
  num_threads: 1
  out_json: null            # also write the returned numbers to this JSON file (scripts/demo.py: outputs/demo[/seed<N>]/eval_<split>.json)
  model_ckpt: null          # with model=<baseline>: its checkpoint (null: <ckpt_dir>/<stage>.ckpt; nsman/eval/baselines.py)
  scene_ckpt: null          # with model=nsvqa_*: the nsvqa_scene checkpoint (null: <ckpt_dir>/nsvqa_scene.ckpt)
