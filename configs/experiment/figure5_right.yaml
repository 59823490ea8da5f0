# @package _global_
# Fig. 5 (right): VQA accuracy (val, closed questions: the holistic models answer no REF) vs the number of
# training question-answer pairs, for NS-MAN and NS-VQA (both pretrained on `programs` supervised programs;
# paper: 500) and the holistic baselines CNN-LSTM-SAN, CNN-LSTM-RN, CNN-GRU-FiLM. NS-MAN's grounders and tagger
# are checkpoints/<data>/'s; NS-VQA's scene parser is checkpoints/<data>/nsvqa_scene.ckpt (trained once into
# the sweep folder when absent). A holistic model trains on the closed pairs among them.
#
# The sweep with its table and plot (nsman/pipelines/figure5.py; the plot reads whatever runs exist and names
# the missing ones):
#   python scripts/reproduce.py figure=5 data=mini panels=right [budget=quick|standard|full] [seeds=0,1,2]
# The same training as a Hydra multirun (one job = every model of one amount x seed, in
# multirun/figure5_right/<data>/<its overrides>/checkpoints/):
#   python train.py -m experiment=figure5_right 'paths.ckpt_dir=${paths.output_dir}/checkpoints' hydra/launcher=joblib hydra.launcher.n_jobs=2
#   python train.py -m experiment=figure5_right 'paths.ckpt_dir=${paths.output_dir}/checkpoints' hydra/launcher=submitit_slurm hydra.launcher.partition=<p> hydra.launcher.timeout_min=240
defaults:
  - override /data: mini

n_qa: null                   # training question-answer pairs of every model (null: all)
stages:
  parser:
    datamodule: {n_samples: 500, n_eval: 500}
  reinforce:
    datamodule: {n_samples: '${n_qa}'}
    model:
      tagger_ckpt: ${paths.root_dir}/checkpoints/${data.name}/tagger.ckpt
      grounders_ckpt: ${paths.root_dir}/checkpoints/${data.name}/grounders.ckpt
  nsvqa_parser:
    datamodule: {n_samples: 500}
  nsvqa_reinforce:
    datamodule: {n_samples: '${n_qa}'}
  san:
    datamodule: {n_questions: '${n_qa}'}
  rn:
    datamodule: {n_questions: '${n_qa}'}
  film:
    datamodule: {n_questions: '${n_qa}'}
split: val

figure5:
  models:                    # label: the curve's stages (nsman/pipelines/figure5.py builds each chain)
    NS-MAN: nsman
    NS-VQA: nsvqa
    CNN-LSTM-SAN: san
    CNN-LSTM-RN: rn
    CNN-GRU-FiLM: film
  parser: [datamodule.n_eval=500]   # NS-MAN's parser runs (shared with the middle panel's)
  budgets:
    full: {points: [1000, 2000, 5000, 10000, null], programs: 500, seeds: [0, 1, 2], eval_questions: null,
           overrides: {}}
    quick:
      points: [500, 2000]
      programs: 300           # the middle panel's quick parser (its runs are shared); full: 500, as the paper
      seeds: [0]
      eval_questions: 1000
      overrides:              # stage: settings of that model's runs at this budget
        nsvqa_reinforce: [trainer.max_epochs=8]
        san: [trainer.max_epochs=5]
        rn: [trainer.max_epochs=5]
        film: [trainer.max_epochs=5]
    standard:                 # quick's runs, three seeds, the whole val split
      points: [500, 2000]
      programs: 300
      seeds: [0, 1, 2]
      eval_questions: null
      overrides:
        nsvqa_reinforce: [trainer.max_epochs=8]
        san: [trainer.max_epochs=5]
        rn: [trainer.max_epochs=5]
        film: [trainer.max_epochs=5]

hydra:
  sweeper:
    params:
      n_qa: 1000,2000,5000,10000,null
      seed: 0,1,2
  job:
    config:
      override_dirname:
        exclude_keys: [experiment, paths.ckpt_dir, callbacks.progress, logger, paths.root_dir, hydra.launcher.n_jobs]
  sweep:                     # one folder per job, named by its overrides: a rerun finds its finished stages
    dir: ${paths.root_dir}/multirun/figure5_right/${data.name}
    subdir: ${hydra.job.override_dirname}
