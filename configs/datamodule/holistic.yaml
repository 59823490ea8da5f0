# Closed-VQA questions + cached whole-image feature maps for the holistic baselines (configs/stage/{san,rn,film}.yaml).
# The maps (data/<name>/features/image-<encoder>/<split>.pt) are extracted on first use (nsman/data/image_features.py).
_target_: nsman.data.holistic.HolisticDataModule
dataset_dir: ${paths.dataset_dir}
encoder: efficientnet_lite0   # efficientnet_lite0 (offline; stride 16: 112 x 15 x 20 on 320 x 240) | resnet50 (layer3: 1024 x 15 x 20)
image_size: [240, 320]        # (height, width) every image is resized to before the CNN
encoder_weights: null         # resnet50: a local ImageNet state dict (.pth)
batch_size: 64
eval_batch_size: 256
n_scenes: null                # training scenes (null: all); the questions of those scenes
n_questions: null             # training questions (null: all of those scenes')
seed: ${seed}
eval_splits: [val]
