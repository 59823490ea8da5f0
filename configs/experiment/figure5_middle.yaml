# @package _global_
# Fig. 5 (middle): VQA accuracy (val Overall, full pipeline: eval.py task=vqa) vs the number of supervised
# programs of the parser stage, one curve per amount of REINFORCE question-answer pairs. The grounders and the
# tagger are the demo's (checkpoints/<data>/grounders.ckpt, tagger.ckpt); only the parser and REINFORCE vary.
#
# The sweep with its table and plot (nsman/pipelines/figure5.py; parser runs are shared by every curve):
#   python scripts/reproduce.py figure=5 data=mini panels=middle [budget=quick|standard|full] [seeds=0,1,2]
# The same training as a Hydra multirun (one job = parser + REINFORCE of one point x curve x seed, in
# multirun/figure5_middle/<data>/<its overrides>/checkpoints/; evaluate a job with
# python eval.py task=vqa task.parser_ckpt=<that folder>/reinforce.ckpt):
#   python train.py -m experiment=figure5_middle 'paths.ckpt_dir=${paths.output_dir}/checkpoints' hydra/launcher=joblib hydra.launcher.n_jobs=2
#   python train.py -m experiment=figure5_middle 'paths.ckpt_dir=${paths.output_dir}/checkpoints' hydra/launcher=submitit_slurm hydra.launcher.partition=<p> hydra.launcher.timeout_min=120
defaults:
  - override /data: mini

stages:
  parser:
    datamodule: {n_samples: 300, n_eval: 500}
  reinforce:
    datamodule: {n_samples: null}
    model:
      tagger_ckpt: ${paths.root_dir}/checkpoints/${data.name}/tagger.ckpt
      grounders_ckpt: ${paths.root_dir}/checkpoints/${data.name}/grounders.ckpt
split: val

figure5:
  x: datamodule.n_samples      # of the parser stage: supervised programs
  curve: datamodule.n_samples  # of the reinforce stage: question-answer pairs (null: every training question)
  parser: [datamodule.n_eval=500]   # every parser run (its own val metric is not plotted: 500 questions suffice)
  reinforce: []                     # every REINFORCE run (+ its parser, tagger and grounders checkpoints)
  budgets:
    full: {points: [60, 120, 180, 300, 500], curves: [2000, 10000, null], seeds: [0, 1, 2], eval_questions: null,
           parser: [], reinforce: []}
    quick: {points: [60, 120, 300], curves: [500, 2000], seeds: [0], eval_questions: 1000, parser: [], reinforce: []}
    standard: {points: [60, 120, 300], curves: [500, 2000], seeds: [0, 1, 2], eval_questions: null, parser: [],
               reinforce: []}   # quick's runs, three seeds, the whole val split

hydra:
  sweeper:
    params:
      stages.parser.datamodule.n_samples: 60,120,180,300,500
      stages.reinforce.datamodule.n_samples: 2000,10000,null
      seed: 0,1,2
  job:
    config:
      override_dirname:
        exclude_keys: [experiment, paths.ckpt_dir, callbacks.progress, logger, paths.root_dir, hydra.launcher.n_jobs]
  sweep:                     # one folder per job, named by its overrides: a rerun finds its finished stages
    dir: ${paths.root_dir}/multirun/figure5_middle/${data.name}
    subdir: ${hydra.job.override_dirname}
