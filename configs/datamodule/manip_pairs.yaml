# Manipulation pairs (python scripts/manip_pairs.py data=<name>) + replayed training questions (configs/stage/parser_manip.yaml).
_target_: nsman.data.manip.ManipPairsDataModule
dataset_dir: ${paths.dataset_dir}
pairs_dir: manip             # data/<name>/manip/{train,held_out}.jsonl
replay: 600                  # training questions of the dataset replayed with the pairs (VQA / grasp parsing kept)
n_val: 500                   # val questions for val/acc (null: all)
seed: ${seed}
batch_size: 32
