# Real HOTS (Table 3's perception rows): imported from the released layout, never generated.
#   python scripts/reproduce.py table=3 hots_root=/path/to/HOTS_v1
# reads the root with nsman.data.hots and writes data/hots/ (nsman/data/hots_import.py): the "finetune" scenes as
# split train (22 of the paper's 108), the "test" scenes as val (86), the visual features of every instance mask.
# HOTS has no questions and no camera model, so only Cat / Col / Mat are computed on it (REF / VQA need questions).
name: hots
seed: 0
imported: "python scripts/reproduce.py table=3 hots_root=/path/to/HOTS_v1 (nsman.data.hots_import)"
