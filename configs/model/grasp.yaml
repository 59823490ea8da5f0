# GR-ConvNet on per-object heightmaps, analytic grasp maps as targets (configs/stage/grasp.yaml).
_target_: nsman.models.lit_grasp.LitGrasp
channels: 16               # the paper's GR-ConvNet uses 32; 16 trains 3x faster on CPU (0.44 s per batch of 32, 1 thread)
lr: 1.0e-3
cell: 0.004                # heightmap cell (m); the datamodule renders its heightmaps with the same cell and crop
crop: 48
