# @package _global_
# Paper table: task-driven affordance success (every query of gt/affordances.json
# answered on the run's graph by the offline query reasoner).
#   physgraph run -m +experiment=affordance detector=oracle,geometric
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

report:
  metrics: [affordance.success_rate, affordance.mean_iou, affordance.n_queries]
