# @package _global_
# Paper table: articulation (Pred # / Total #, joint-type accuracy, hinge minimum
# distance MD, orientation error OE), pooled over the suite's joints.
#   physgraph run -m +experiment=articulation detector=oracle,geometric
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

report:
  metrics: [articulation.n_pred, articulation.n_gt, articulation.joint_type_accuracy,
            articulation.hinge_min_distance_m, articulation.orientation_error_deg]
