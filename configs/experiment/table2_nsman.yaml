# @package _global_
# Table 2, row "NS-MAN (full neural)" at the mini scale of docs/RESULTS.md (what `make demo` trains and prints).
#
#   python scripts/generate_data.py data=mini
#   python scripts/extract_features.py data=mini encoder=efficientnet_lite0 segmentation=depth
#   python scripts/manip_pairs.py data=mini      # the tagger also learns from 100 robot instructions
#   python train.py experiment=table2_nsman      # the curriculum below, stage after stage
#   python eval.py experiment=table2_nsman       # the row (split=val; also the "GT perception" row)
#
# `stages` lists the curriculum in order, each stage with the values it sets over its stage config
# (configs/stage/<name>.yaml): nsman/pipelines/train.py composes train.yaml with stage=<name> and the
# command line, merges these values, and trains it. A stage whose checkpoint (<paths.ckpt_dir>/<name>.ckpt)
# exists and was trained with the same settings is skipped; one trained with other settings stops the run
# (rerun=true retrains every stage); once a stage trains, every later stage that reads its checkpoint
# (e.g. reinforce: model.parser_ckpt) trains too. Change one stage from the command line under its name:
#   python train.py experiment=table2_nsman stages.tagger.datamodule.n_samples=200 +stages.reinforce.trainer.max_epochs=1
# (`+` where this file does not set the key). data=synhots trains the paper's scale.
defaults:
  - override /data: mini

stages:
  grounders:                 # grounders on the depth-segmented EfficientNet-Lite0 features
    datamodule: {encoder: efficientnet_lite0, segmentation: depth}
  tagger:                    # the tagger from 500 tagged questions
    datamodule: {n_samples: 500}
  parser:                    # the parser from 300 programs
    datamodule: {n_samples: 300}
  reinforce:                 # REINFORCE on every training question-answer pair, anchored by the parser's 300 programs
    datamodule: {n_samples: null}
    model: {supervised_weight: 1.0}

split: val                   # eval.py: the split of the row

hydra:
  run:
    dir: outputs/${task_name}/table2_nsman/${now:%Y-%m-%d_%H-%M-%S}
