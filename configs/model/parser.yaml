# Seq2seq parser over the tag-abstracted query, with its answer-type head (configs/stage/parser.yaml).
_target_: nsman.models.lit_parser.LitParser
hidden: 256                # D_pi (the Bi-GRU has hidden/2 per direction)
embed: 128
dropout: 0.1
lr: 2.0e-3
attn_weight: 1.0           # weight of the slot-attention loss (binding supervision)
word_dropout: 0.1          # plain words -> <UNK> during training (robustness to unseen phrasings)
constrained: true          # grammar-constrained decoding: well-typed prefixes, every tagged phrase bound once
answer_types: true         # answer-type head: a program may only end in a value type it gives >= answer_floor
answer_weight: 1.0         # weight of its cross-entropy (the label: the type of the program's value)
answer_floor: 0.1
answer_roots: true         # the head's classes also name a Bool / Action program's last primitive (greater vs less, exist, grasp ...)
eval_splits: [val, gen_test]
num_threads: 1
prior_weight: 2.0          # beam search: reorder by log p + weight x the program prior of the training examples (0: off; docs/parser.md)
prior_k: 20                # the prior's nearest training examples (MiniLM sentence cosine, concept phrases as one word per tag)
prior_temperature: 0.05    # softmax temperature of their votes
prior_candidates: 4        # programs of the nearest examples (with the query's phrases) scored into the beam by the seq2seq (0: none)
prior_gate: 0.99           # ... unless its best program is at least this probable: left as decoded, no embedding (1: never)
