# @package _global_
# Ablation over N_v (voxels sampled per object AABB) with the paper's voxel mass model
# (the default `auto` model uses shells for hollow objects, where N_v does not matter).
#   physgraph run -m +experiment=ablation_n_voxels
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

pipeline:
  mass:
    model: voxel

hydra:
  sweeper:
    params:
      pipeline.mass.n_voxels: 8,16,32,64,128,256

report:
  metrics: [mass.ade, mass.alde, mass.ape, mass.mnre]
