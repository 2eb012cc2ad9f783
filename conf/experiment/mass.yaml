# @package _global_
# Paper table: mass estimation (ADE, ALDE, APE, MnRE against the assets' annotated masses).
#   physgraph run -m +experiment=mass pipeline.mass.model=auto,voxel
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

report:
  metrics: [mass.ade, mass.alde, mass.ape, mass.mnre, mass.n_evaluated]
