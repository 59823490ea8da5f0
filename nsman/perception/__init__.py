"""Scene encoder (paper, Methodology "Scene Encoder"): RGB-D -> segmented objects -> normalised 3D
boxes, per-object heightmaps, frozen visual features, grasps, relation features -> SceneGraph.

Modules: :mod:`.images` (reading RGB-D with named errors), :mod:`.segmentation` (gt, depth,
maskrcnn backends), :mod:`.geometry` (back-projection, table plane, 3D boxes, heightmaps),
:mod:`.crops` (masked object crops), :mod:`.encoders` (resnet50, efficientnet_lite0, cnn),
:mod:`.grasping` (GR-ConvNet and analytic backends), :mod:`.relation_features`, :mod:`.matching`
(predicted-to-ground-truth objects), :mod:`.scene_encoder` (``SceneEncoder``).
"""
