# NS-VQA's program generator fine-tuned with REINFORCE on question-answer pairs (configs/stage/nsvqa_reinforce.yaml).
# Rewards: the sampled program's answer on the GT training scene (SymbolicBackend), as ns-vqa's reason/trainer.py.
_target_: nsman.models.lit_nsvqa_parser.LitNSVQAReinforce
parser_ckpt: ${paths.ckpt_dir}/nsvqa_parser.ckpt   # python train.py stage=nsvqa_parser
dataset_dir: ${paths.dataset_dir}
lr: 5.0e-4                  # ns-vqa: 1e-5 for up to 1M iterations; CPU mini: 16 epochs (1e-4 for 8 epochs: val 33.4, docs/baselines.md)
baseline_decay: 0.9
samples_per_question: 2
max_len: 30
keep_best: true             # as NS-MAN's reinforce: the weights of the best val/acc (the start included)
eval_split: val
num_threads: 1
