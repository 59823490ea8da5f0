# IOB concept tagger (configs/stage/tagger.yaml).
_target_: nsman.models.lit_tagger.LitTagger
arch: transformer          # transformer (pretrained token classifier) | gru (GloVe + Bi-GRU baseline)
text_model: minilm         # minilm (offline, shipped) | distilbert-base-uncased (local HF cache only) | a model dir
hidden: 128                # GRU baseline only
freeze_embeddings: true    # transformer only: keep the pretrained (word-piece) embedding layer fixed (4x cheaper optimiser step)
lr: null                   # null: 1.5e-4 transformer, 3e-3 gru
eval_splits: [val, gen_test]
num_threads: 1
precision: bf16            # bf16: bf16 autocast for the transformer (training and predict_tags; fast on AMX CPUs) | 32
lr_schedule: null          # linear: warm up over the first 10% of steps, then decay linearly to 0 | null: constant
augment: 0.3               # probability per concept phrase of swapping in another training phrase of its tag
seed: ${seed}
augment_unseen: 0.4        # probability per category / colour / material / location phrase of swapping in a random English word (same tag)
augment_unseen_o: 0.1      # probability per word outside the phrases of swapping in a random English word (tagged O)
augment_unseen_part: 0.0   # probability per multi-word open-class phrase of swapping all its words but one for random words (same tags)
augment_compound: 0.0      # probability per category phrase of extending it with random words before / after it into a compound name (same tag)
forbid_repeat: true        # decoding: no phrase directly after another phrase of the same type
type_prior: true           # decoding: words outside the training questions get the meaning prior over the training concept words per type
type_weight: 3.0           # weight of that prior's z-scores (log-probability units); 0: off
type_spaces: [minilm, glove]   # embedding spaces the prior sums
type_colour_lexicon: 3.0   # z units added to the colour type of a word the colour-name lexicon (XKCD / CSS4) knows; 0: off
compound_gate: 3.0         # decoding: unseen words join a touching category phrase as one name unless the prior backs their type by this z; 0: off
lexicon_types: true        # decoding: a one-word training concept word keeps its vocabulary types ("glass" material, "closest" location); "one(s)" O
hyper_than: true           # decoding: a hyper-relation ("closer to m than k") needs a free "than" after it
trim_articles: true        # decoding: no concept phrase ends in an article ("behind the" -> "behind")
relation_anchor: true      # decoding: a relation with nothing after it in its clause is a location ("the cup on the left.")
# type_words / seen_words: set by the module at setup (the vocabulary's training concept words per tag, the training
# split's words) and stored in the checkpoint's config; not keys here, so that a stored checkpoint's filled values
# count as "what the module added", not as other settings (train.py experiment=... reuses it); +model.type_words=...
# gives them by hand.
