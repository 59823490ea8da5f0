# Concept grounders (visual F^alpha, spatial F^R / F^H) over cached encoder features (configs/stage/grounders.yaml).
_target_: nsman.models.lit_grounders.LitGrounders
text_model: minilm            # minilm | distilbert-base-uncased (local cache only) | glove | hashing (tests)
text_mode: contextual         # contextual | static (see text_models.embed_phrases)
joint_dim: 256                # D_j, the joint embedding dimension of the visual grounders
spatial_dim: 128              # D_j of F^R / F^H
gamma: 0.2                    # hinge margin, also the filter margin of Table 1
lr: 0.001
weight_decay: 0.0001
word_augment: 0.5             # share of positives embedded by one random training word of their concept
spatial_weight: 1.0
memory_negatives: true        # also use every other seen concept of the memory as a negative concept
# F^H input: delta (the paper's delta r_nmk = r_nm - r_nk; b_n cancels out of it, so "closer to m than to k"
# is not a function of it: hyper F1 ~73% on mini) | delta_pair ([delta r_nmk ; r_nm]: ~92.5%) | delta_zeta
# ([delta r_nmk ; r_nm ; zeta^H], zeta^H the appendix's hyper-relation tests on the boxes, as r_nm carries the
# binary ones: 98.7%, what the tests give on the estimated boxes). With hyper_hidden > 0 F^H's Theta_1^H is a
# GELU MLP. See docs/grounders.md.
hyper_input: delta_zeta
hyper_hidden: 128
relation_hidden: 0            # >0: F^R's Theta_1 is a GELU MLP of this width (the paper: linear; docs/grounders.md)
min_concept_positives: 0      # >0: also calibrate a filter floor per seen concept with this many positives
