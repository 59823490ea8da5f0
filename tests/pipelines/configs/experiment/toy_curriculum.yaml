# @package _global_
# Two toy stages in order, as configs/experiment/table2_nsman.yaml trains the curriculum.
stages:
  toy:
    model: {hidden: 6}
  toy_tuned:
    model: {hidden: 6}
