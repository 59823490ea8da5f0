# A sample of training questions with their tags and programs (configs/stage/tagger.yaml, parser.yaml set n_samples).
_target_: nsman.data.questions.QuestionsDataModule
dataset_dir: ${paths.dataset_dir}
n_samples: null            # training questions, uniform over families / templates (null: every one)
seed: ${seed}
batch_size: 32
eval_splits: [val, gen_test]
n_eval: null               # evaluate on this many questions per split (null: all)
sample_by: template        # template: every template once before any twice | family: uniform over families first
manip_pairs: 0             # manipulation pairs (data/<name>/manip/train.jsonl, scripts/manip_pairs.py) added to the training records
pairs_dir: manip
