# @package _global_
# Fig. 5 (left): the concept tagger's entity F1 (val and gen_test) vs the number of tagged training questions,
# for the pretrained-transformer tagger (MiniLM; distilBERT where its weights are in the local Hugging Face
# cache) and the GloVe + Bi-GRU baseline (model.arch=gru).
#
# The sweep with its table and plot (nsman/pipelines/figure5.py; every run in
# checkpoints/<data>/sweeps/<stage>-<hash of its overrides>/, a finished run is never redone):
#   python scripts/reproduce.py figure=5 data=mini panels=left [budget=quick|standard|full] [seeds=0,1,2]
# The same training as a Hydra multirun (hydra.sweeper.params below; one job per point x tagger x seed, each in
# multirun/figure5_left/<data>/<its overrides>/checkpoints/, so a rerun skips the finished jobs):
#   python train.py -m experiment=figure5_left 'paths.ckpt_dir=${paths.output_dir}/checkpoints' hydra/launcher=joblib hydra.launcher.n_jobs=2
#   python train.py -m experiment=figure5_left 'paths.ckpt_dir=${paths.output_dir}/checkpoints' hydra/launcher=submitit_slurm hydra.launcher.partition=<p> hydra.launcher.timeout_min=60
#   (+ model.text_model=distilbert-base-uncased for distilBERT; to override a tagger setting add stage=tagger, e.g. stage=tagger datamodule.n_samples=500)
defaults:
  - override /data: mini

stages:
  tagger: {}                 # configs/stage/tagger.yaml; the swept values come from the command line / sweeper
split: val

# What nsman/pipelines/figure5.py runs: every curve at every point of the budget, once per seed.
figure5:
  stage: tagger
  x: datamodule.n_samples    # the swept setting: tagged training questions
  curves:                    # label: the tagger stage's settings
    MiniLM: [model.arch=transformer, model.text_model=minilm, datamodule.manip_pairs=0]
    distilBERT: [model.arch=transformer, model.text_model=distilbert-base-uncased, datamodule.manip_pairs=0]   # skipped (and named) without local weights
    GloVe GRU: [model.arch=gru, datamodule.manip_pairs=0]
  budgets:
    full: {points: [50, 100, 200, 500, 1000, 2000], seeds: [0, 1, 2], overrides: []}
    quick: {points: [50, 200, 500], seeds: [0], overrides: []}
    standard: {points: [50, 200, 500], seeds: [0, 1, 2], overrides: []}   # quick's points, three seeds (error bars)

hydra:
  sweeper:
    params:
      stage: tagger          # the swept keys are the tagger's (eval.py has no stage group, so not in defaults)
      datamodule.n_samples: 50,100,200,500,1000,2000
      model.arch: transformer,gru
      seed: 0,1,2
  job:
    config:
      override_dirname:
        exclude_keys: [experiment, stage, paths.ckpt_dir, callbacks.progress, logger, paths.root_dir, hydra.launcher.n_jobs]
  sweep:                     # one folder per job, named by its overrides: a rerun finds its finished stages
    dir: ${paths.root_dir}/multirun/figure5_left/${data.name}
    subdir: ${hydra.job.override_dirname}
