# @package _global_
# Parser fine-tuned end to end with REINFORCE on question-answer pairs only (grounders frozen):
#   python train.py stage=reinforce [reinforce.n_questions=8000] [reinforce.epochs=3]
# Reward 1 when the sampled program's executed answer (NeuralBackend over cached detections) is the
# gold answer; moving-average baseline (decay 0.9). Writes ${paths.ckpt_dir}/reinforce.ckpt, a drop-in
# parser checkpoint (eval.py task=vqa reads it by default).
stage_name: reinforce

reinforce:
  parser_ckpt: ${paths.ckpt_dir}/parser.ckpt        # python train.py stage=parser
  tagger_ckpt: ${paths.ckpt_dir}/tagger.ckpt        # python train.py stage=tagger (tags every question once)
  grounders_ckpt: ${paths.ckpt_dir}/grounders.ckpt  # python train.py stage=grounders (frozen)
  n_questions: null          # training question-answer pairs (null: every training question); no programs read
  n_eval: 500                # val questions for val/acc
  lr: 3.0e-4
  baseline_decay: 0.9
  samples_per_question: 2    # sampled programs per question per step
  batch_size: 32
  epochs: 3
  use_gold_tags: false       # true: the record's tags instead of the tagger's
  keep_best: true            # the checkpoint keeps the weights of the best val/acc (the start included)
  supervised_weight: 1.0     # + this x the parser stage's loss on its own training programs (0: pure REINFORCE)
  supervised_batch: 16       # programs per step for that term
  answer_weight: 1.0         # + this x the answer-type head's loss toward the rewarded samples' / gold answers' types
  restrict_samples: false    # true: samples end only in the types the answer-type head allows (as decoding does)
  num_threads: 1

module:
  _target_: nsman.models.lit_reinforce.LitReinforce
  parser_ckpt: ${reinforce.parser_ckpt}
  tagger_ckpt: ${reinforce.tagger_ckpt}
  grounders_ckpt: ${reinforce.grounders_ckpt}
  dataset_dir: ${paths.dataset_dir}
  lr: ${reinforce.lr}
  baseline_decay: ${reinforce.baseline_decay}
  samples_per_question: ${reinforce.samples_per_question}
  use_gold_tags: ${reinforce.use_gold_tags}
  keep_best: ${reinforce.keep_best}
  supervised_weight: ${reinforce.supervised_weight}
  supervised_batch: ${reinforce.supervised_batch}
  answer_weight: ${reinforce.answer_weight}
  restrict_samples: ${reinforce.restrict_samples}
  eval_split: val
  num_threads: ${reinforce.num_threads}

datamodule:
  _target_: nsman.data.questions.QuestionsDataModule
  dataset_dir: ${paths.dataset_dir}
  n_samples: ${reinforce.n_questions}
  seed: ${seed}
  batch_size: ${reinforce.batch_size}
  eval_splits: [val]
  n_eval: ${reinforce.n_eval}

trainer:
  max_epochs: ${reinforce.epochs}
  num_sanity_val_steps: 0
  log_every_n_steps: 5

monitor: val/acc
monitor_mode: max
