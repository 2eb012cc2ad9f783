# @package _global_
# Paper table: scene-graph recall (objects and functional elements R3, edges and
# triplets R5).
#   physgraph run -m +experiment=scene_graph detector=oracle,geometric
defaults:
  - override /dataset: suite
  - override /exporter: [json]

dataset:
  path: ${oc.env:PHYSGRAPH_SUITE,bench/full}

report:
  metrics: [scene_graph.objects.recall.3, scene_graph.functional.recall.3,
            scene_graph.edges.recall.5, scene_graph.triplets.recall.5]
