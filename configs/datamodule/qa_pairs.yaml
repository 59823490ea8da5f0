# Question-answer pairs for REINFORCE (configs/stage/reinforce.yaml): no program is read.
_target_: nsman.data.questions.QuestionsDataModule
dataset_dir: ${paths.dataset_dir}
n_samples: null            # training question-answer pairs (null: every training question)
seed: ${seed}
batch_size: 32
eval_splits: [val]
n_eval: 500                # val questions for val/acc (which keep_best also uses to pick the epoch)
