# @package _global_
# Ablation over backends: detector x part segmenter, every table's headline columns.
#   physgraph run -m +experiment=ablation_backends
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

hydra:
  sweeper:
    params:
      detector: geometric,oracle
      part_segmenter: geometric,oracle

report:
  metrics: [objects.recall, segmentation.miou, articulation.joint_type_accuracy,
            articulation.orientation_error_deg, mass.alde, mass.mnre,
            scene_graph.functional.recall.3, scene_graph.edges.recall.5,
            affordance.success_rate]
