# @package _global_
# Ablation over the number of key frames per object given to the reasoner.
#   physgraph run -m +experiment=ablation_keyframes
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

hydra:
  sweeper:
    params:
      pipeline.keyframes.count: 1,2,3,5,8

report:
  metrics: [articulation.n_pred, articulation.joint_type_accuracy,
            articulation.hinge_min_distance_m, articulation.orientation_error_deg,
            mass.alde, mass.mnre]
