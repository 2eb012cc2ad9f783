# @package _global_
# Ablation over lambda (weight of the geometric term in the association score).
#   physgraph run -m +experiment=ablation_lambda
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

hydra:
  sweeper:
    params:
      pipeline.association.lambda_geo: 0.0,0.15,0.3,0.5,0.7,1.0

report:
  metrics: [objects.n_pred, objects.precision, objects.recall, objects.mean_iou,
            segmentation.miou, segmentation.instance_mean_iou]
