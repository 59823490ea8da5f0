# NS-MAN parser + CLIP grounder (Table 8): attribute steps by open_clip on mask crops, spatial steps by the
# SymbolicBackend's heuristics on the scene graph boxes. Nothing is downloaded:
#   python eval.py task=parser grounder=clip grounder.weights=/models/clip/ViT-B-32.pt [split=gen_test]
_target_: nsman.models.clip_grounder.CLIPBackend
weights: null               # a local open_clip checkpoint (.pt / .bin / .safetensors) or a local-dir folder
model_name: ViT-B-32        # the open_clip architecture of those weights
model_config: null          # an open_clip model-config JSON for an architecture open_clip does not ship
dataset_dir: ${paths.dataset_dir}   # rgb.png + mask.png per scene (GT masks)
background: grey            # outside the mask: grey | black | keep
margin: 0.1                 # crop margin, fraction of the mask box's longer side
rule: argmax                # filter keeps argmax == concept; threshold: P(concept) >= threshold
threshold: 0.5
logit_scale: null           # null: the model's own
device: cpu
batch_size: 32
spatial:
  _target_: nsman.dsl.backends.symbolic.SymbolicBackend
