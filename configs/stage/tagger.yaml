# @package _global_
# Concept tagger: python train.py stage=tagger tagger.n_samples=500 [tagger.arch=gru] [tagger.text_model=minilm|distilbert-base-uncased]
stage_name: tagger

tagger:
  n_samples: 500             # tagged training questions, uniform over families / templates
  arch: transformer          # transformer (pretrained token classifier) | gru (GloVe + Bi-GRU baseline)
  text_model: minilm         # minilm (offline, shipped) | distilbert-base-uncased (local HF cache only) | a model dir
  freeze_embeddings: false   # transformer only: keep the pretrained (word-piece) embedding layer fixed
  hidden: 128                # GRU baseline only
  lr: null                   # null: 1e-4 transformer, 3e-3 gru
  epochs: 8
  batch_size: 16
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

datamodule:
  _target_: nsman.data.questions.QuestionsDataModule
  dataset_dir: ${paths.dataset_dir}
  n_samples: ${tagger.n_samples}
  seed: ${seed}
  batch_size: ${tagger.batch_size}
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
