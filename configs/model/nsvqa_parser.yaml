# NS-VQA's word-level seq2seq program generator (configs/stage/nsvqa_parser.yaml; docs/baselines.md).
_target_: nsman.models.lit_nsvqa_parser.LitNSVQAParser
embed: 64                   # ns-vqa: 300 (CPU: 64, BASELINES.md)
hidden: 128                 # ns-vqa: 2-layer Bi-LSTM 256 per direction, decoder 512 (CPU: 1 x 128, decoder 256)
layers: 1
lr: 7.0e-4                  # ns-vqa: Adam 7e-4
max_len: 30
eval_splits: [val, gen_test]
num_threads: 1
