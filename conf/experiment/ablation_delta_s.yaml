# @package _global_
# Ablation over delta_s (similarity below which a detection starts a new object).
#   physgraph run -m +experiment=ablation_delta_s
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

hydra:
  sweeper:
    params:
      pipeline.association.delta_s: 0.1,0.2,0.25,0.3,0.4,0.5

report:
  metrics: [objects.n_pred, objects.precision, objects.recall, objects.mean_iou,
            segmentation.miou, segmentation.instance_mean_iou]
