# @package _global_
# Paper table: articulation (Pred # / Total #, joint-type accuracy over Pred #, hinge
# minimum distance MD, orientation error OE), pooled over the suite's joints; and the
# joint-type recall over Total # beside it.
#   physgraph run -m +experiment=articulation detector=oracle,geometric
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

report:
  metrics: [articulation.n_pred, articulation.n_gt, articulation.joint_type_accuracy,
            articulation.joint_type_recall, articulation.hinge_min_distance_m,
            articulation.orientation_error_deg]
