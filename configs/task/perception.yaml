# @package _global_
# python eval.py task=perception data=mini [split=val] [task.limit=10]
task:
  name: perception
  _target_: nsman.eval.perception.run
  segmentation: [depth, maskrcnn]          # backends to score (gt boxes are always reported)
  segmentation_params:
    depth: {}
    maskrcnn: {ckpt: "${task.detector_ckpt}", score_threshold: 0.5}
  detector_ckpt: ${paths.ckpt_dir}/detector.ckpt   # python train.py stage=detector
  grasp_ckpt: ${paths.ckpt_dir}/grasp.ckpt         # python train.py stage=grasp
  heightmap: {cell: 0.004, crop: 48}
  analytic_reference: true
  min_gt_area: 40
  threads: 1
  limit: null
  progress: true
