# The parser fine-tuned on manipulation pairs with its own supervised loss (configs/stage/parser_manip.yaml).
_target_: nsman.models.lit_parser_manip.LitParserManip
parser_ckpts:                # the first that exists is fine-tuned
  - ${paths.ckpt_dir}/reinforce.ckpt   # python train.py stage=reinforce
  - ${paths.ckpt_dir}/parser.ckpt      # python train.py stage=parser
tagger_ckpt: ${paths.ckpt_dir}/tagger.ckpt   # tags the metric's queries (null: the records' gold tags)
lr: 1.0e-3
word_dropout: null           # null: the parser's own (configs/model/parser.yaml: 0.1)
eval_splits: [manip, val]    # the held-out pairs, the dataset's val questions
num_threads: 1
