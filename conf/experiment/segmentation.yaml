# @package _global_
# Paper table: open-vocabulary 3D semantic segmentation and object instances, on every
# scene of the benchmark suite (`physgraph bench-data --suite full --out bench/full`).
#   physgraph run -m +experiment=segmentation detector=geometric,oracle
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

report:
  metrics: [segmentation.miou, segmentation.fmiou, segmentation.macc, segmentation.facc,
            segmentation.instance_mean_iou, objects.precision, objects.recall]
