# @package _global_
# The hand-written free-form dev set: python eval.py task=freeform data=mini [split=val] [task.n_scenes=5]
# Scored by denotation: each instruction on the first n_scenes scenes (sorted ids) where its reference
# program executes on the ground-truth scene graph; GT perception and full pipeline (docs/freeform.md).
task:
  name: freeform
  _target_: nsman.eval.freeform.run
  tagger_ckpt: ${paths.ckpt_dir}/tagger.ckpt
  parser_ckpt: null          # null: the first of parser_manip / reinforce / parser .ckpt in ${paths.ckpt_dir} (the robot's choice)
  grounders_ckpt: ${paths.ckpt_dir}/grounders.ckpt
  encoder: null             # null: the encoder / segmentation the grounders were trained on
  segmentation: null
  use_floor: true           # NeuralBackend filter with the calibrated similarity floor
  relax_unique: true        # unique takes a near-miss of an empty set / a clear leader of an ambiguous one (docs/grounders.md)
  unseen: snap              # a word the grounders do not know: its nearest concept, and each of its `readings` nearest
                            # in turn until the program executes (snap); embed: the word's own text embedding, one reading
  readings: 3               # nearest concepts tried per unknown word (1: the nearest only; nsman/models/neural_backend.py)
  n_best: 4                 # beam width; the full pipeline answers with the first program that executes (as task=vqa)
  prior_weight: null         # the program prior's weight in the beam (null: the parser checkpoint's, 2; 0: off)
  prior_candidates: null     # programs of the nearest training examples added to the beam, scored by the seq2seq (null: the checkpoint's; 0: none)
  prior_gate: null           # a beam whose best program is at least this probable is left as decoded (null: the checkpoint's; 1: never)
  gt_guided: false          # GT perception with the most probable program (as task=vqa's GT row); true: execution-guided
  n_scenes: 5               # scenes per instruction: the first (sorted ids) where the reference program executes
  full_pipeline: true       # false: GT perception only (no grounders / feature cache needed)
  dev_set: null             # null: nsman/questions/freeform/dev.jsonl
  out_json: ${paths.root_dir}/outputs/freeform/${data.name}_${split}.json   # per-instruction results
  num_threads: 1
