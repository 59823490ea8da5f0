# @package _global_
# Table 4, row "NS-MAN (full neural)" and its ablations "GT perception" and "GT perception + GT tags"
# (all three printed by the one evaluation) at the mini scale of docs/RESULTS.md. The same trained
# model as Table 2 (configs/experiment/table2_nsman.yaml, whose header describes `stages`), evaluated on
# gen_test, the questions with held-out words:
#   python train.py experiment=table4_nsman      # skips every stage table2_nsman already trained
#   python eval.py experiment=table4_nsman
defaults:
  - table2_nsman

split: gen_test

hydra:
  run:
    dir: outputs/${task_name}/table4_nsman/${now:%Y-%m-%d_%H-%M-%S}
