# @package _global_
# Seq2seq parser from ground-truth programs: python train.py stage=parser parser.n_programs=300
stage_name: parser

parser:
  n_programs: 300            # training questions with programs, uniform over families / templates
  hidden: 256                # D_pi (the Bi-GRU has hidden/2 per direction)
  embed: 128
  dropout: 0.1
  lr: 2.0e-3
  attn_weight: 1.0           # weight of the slot-attention loss (binding supervision)
  word_dropout: 0.1          # plain words -> <UNK> during training (robustness to unseen phrasings)
  constrained: true          # grammar-constrained decoding: well-typed prefixes, every tagged phrase bound once
  answer_types: true         # answer-type head: a program may only end in a value type it gives >= answer_floor
  answer_weight: 1.0         # weight of its cross-entropy (the label: the type of the program's value)
  answer_floor: 0.1
  epochs: 60
  batch_size: 32
  n_eval: null               # evaluate on this many questions per split (null: all)
  sample_by: template        # template: every template once before any twice | family: uniform over families first
  num_threads: 1

module:
  _target_: nsman.models.lit_parser.LitParser
  hidden: ${parser.hidden}
  embed: ${parser.embed}
  dropout: ${parser.dropout}
  lr: ${parser.lr}
  attn_weight: ${parser.attn_weight}
  word_dropout: ${parser.word_dropout}
  constrained: ${parser.constrained}
  answer_types: ${parser.answer_types}
  answer_weight: ${parser.answer_weight}
  answer_floor: ${parser.answer_floor}
  eval_splits: [val, gen_test]
  num_threads: ${parser.num_threads}

datamodule:
  _target_: nsman.data.questions.QuestionsDataModule
  dataset_dir: ${paths.dataset_dir}
  n_samples: ${parser.n_programs}
  seed: ${seed}
  batch_size: ${parser.batch_size}
  eval_splits: [val, gen_test]
  n_eval: ${parser.n_eval}
  sample_by: ${parser.sample_by}

trainer:
  max_epochs: ${parser.epochs}
  check_val_every_n_epoch: ${parser.epochs}   # evaluate the full splits once, at the end
  num_sanity_val_steps: 0
  log_every_n_steps: 5

monitor: val/acc
monitor_mode: max
