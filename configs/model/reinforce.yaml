# The parser fine-tuned end to end with REINFORCE on question-answer pairs (configs/stage/reinforce.yaml).
# Reward 1 when the sampled program's executed answer (NeuralBackend over cached detections) is the gold
# answer; moving-average baseline. The tagger and the grounders are frozen.
_target_: nsman.models.lit_reinforce.LitReinforce
parser_ckpt: ${paths.ckpt_dir}/parser.ckpt        # python train.py stage=parser
tagger_ckpt: ${paths.ckpt_dir}/tagger.ckpt        # python train.py stage=tagger (tags every question once)
grounders_ckpt: ${paths.ckpt_dir}/grounders.ckpt  # python train.py stage=grounders (frozen)
dataset_dir: ${paths.dataset_dir}
lr: 3.0e-4
baseline_decay: 0.9
samples_per_question: 2    # sampled programs per question per step
use_gold_tags: false       # true: the record's tags instead of the tagger's
tag_cache: true            # keep the tagger's tags beside its checkpoint (<stem>.tags.jsonl): a rerun tags nothing again
keep_best: true            # the checkpoint keeps the weights of the best val/acc (the start included)
supervised_weight: 1.0     # + this x the parser stage's loss on its own training programs (0: pure REINFORCE)
supervised_batch: 16       # programs per step for that term
answer_weight: 1.0         # + this x the answer-type head's loss toward the rewarded samples' / gold answers' types
restrict_samples: false    # true: samples end only in the types the answer-type head allows (as decoding does)
eval_split: val
num_threads: 1
grow_vocabulary: true      # the parser's input vocabulary grows by every training question's plain words (new rows start as <UNK>)
