# HOTS-like stand-in domain (issue 18, Table 3): the 46 HOTS-catalogue instances as procedural models
# (nsman/domain/data/hots_sim_shapes.tsv) under a look deliberately unlike SynHOTS's (nsman/world/looks.py:
# warm side lighting varying per scene, four table surfaces = the HOTS scene kinds, tinted materials, a
# higher near-top-down camera, depth noise and dropout), 108 scenes as the paper's HOTS: 22 fine-tune + 86 test.
#   python scripts/generate_data.py data=hots_sim        # ~1 min on 2 cores; writes data/hots_sim/ and its HOTS export
# Split names: the generator's splits are train / val / gen_test, so fine-tune = train (22) and test = val (86;
# questions in the training vocabulary, as the parser is transferred unchanged); no gen_test. The export
# (data/hots_sim/HOTS_v1/, the released HOTS layout, read by nsman.data.hots with hots_root=data/hots_sim)
# names the scenes so that nsman.data.hots.hots_splits gives back exactly these 22 / 86.
name: hots_sim
seed: 0
catalogue: hots          # nsman.domain.catalogue.CATALOGUES: the HOTS instances with shapes and sizes
look: hots               # nsman.world.looks.LOOKS
splits:
  train: 22              # HOTS "finetune"
  val: 86                # HOTS "test"
  gen_test: 0
image:
  width: 320
  height: 240
n_objects: [6, 12]       # HOTS scenes are cluttered tables (real per-scene counts are unpublished)
crowded_fraction: 0.5
distractors: [1, 3]
per_scene: 53            # 5,676 HOTS scene-question pairs / 108 scenes in the paper
export: hots             # scripts/generate_data.py writes <out_dir>/HOTS_v1 after the scenes and questions
