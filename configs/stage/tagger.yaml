# @package _global_
# Concept tagger: python train.py stage=tagger tagger.n_samples=500 [tagger.arch=gru] [tagger.text_model=minilm|distilbert-base-uncased]
stage_name: tagger

tagger:
  n_samples: 500             # tagged training questions, uniform over families / templates
  arch: transformer          # transformer (pretrained token classifier) | gru (GloVe + Bi-GRU baseline)
  text_model: minilm         # minilm (offline, shipped) | distilbert-base-uncased (local HF cache only) | a model dir
  freeze_embeddings: true    # transformer only: keep the pretrained (word-piece) embedding layer fixed (4x cheaper optimiser step)
  hidden: 128                # GRU baseline only
  lr: null                   # null: 1.5e-4 transformer, 3e-3 gru
  lr_schedule: null          # linear: warm up over the first 10% of steps, then decay linearly to 0 | null: constant
  precision: bf16            # bf16: bf16 autocast for the transformer (training and predict_tags; fast on AMX CPUs) | 32
  augment: 0.3               # probability per concept phrase of swapping in another training phrase of its tag
  epochs: 4                  # 4 x 63 steps: ~90 s wall with the final evaluation on 2 loaded CPU cores (was 8 x 32, 490 s)
  batch_size: 8
  eval_batch_size: 4096      # questions per validation batch (predict_tags length-sorts within it)
  n_eval: null               # evaluate on this many questions per split (null: all)
  sample_by: template        # template: every template once before any twice | family: uniform over families first
  num_threads: 1

module:
  _target_: nsman.models.lit_tagger.LitTagger
  arch: ${tagger.arch}
  text_model: ${tagger.text_model}
  hidden: ${tagger.hidden}
  freeze_embeddings: ${tagger.freeze_embeddings}
  lr: ${tagger.lr}
  eval_splits: [val, gen_test]
  num_threads: ${tagger.num_threads}
  precision: ${tagger.precision}
  lr_schedule: ${tagger.lr_schedule}
  augment: ${tagger.augment}
  seed: ${seed}

datamodule:
  _target_: nsman.data.questions.QuestionsDataModule
  dataset_dir: ${paths.dataset_dir}
  n_samples: ${tagger.n_samples}
  seed: ${seed}
  batch_size: ${tagger.batch_size}
  eval_batch_size: ${tagger.eval_batch_size}
  eval_splits: [val, gen_test]
  n_eval: ${tagger.n_eval}
  sample_by: ${tagger.sample_by}

trainer:
  max_epochs: ${tagger.epochs}
  check_val_every_n_epoch: ${tagger.epochs}   # evaluate the full splits once, at the end
  num_sanity_val_steps: 0
  log_every_n_steps: 5

monitor: val/f1
monitor_mode: max
