# @package _global_
# python eval.py task=grounders data=mini [split=val] [task.grounders_ckpt=...]
# Table-3-style top-1 attribute accuracy, F1 per relation, and REF / VQA accuracy of ground-truth
# programs on the NeuralBackend next to the SymbolicBackend (the difference is the perception error).
task:
  name: grounders
  _target_: nsman.eval.grounders.run
  grounders_ckpt: ${paths.ckpt_dir}/grounders.ckpt
  encoder: null          # null: the encoder / segmentation the checkpoint was trained on
  segmentation: null
  max_questions: null    # evaluate only the first N questions of the split
  filter_rule: rivals    # rivals (c must beat every rival concept) | compete (that and within gamma of the best) | margin (Table 1: within gamma of the best, and a floor)
  use_floor: true        # margin rule: also the calibrated similarity floor (false: pure Table-1 margin rule)
