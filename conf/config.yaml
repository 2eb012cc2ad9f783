# The default PhysGraph run: the offline backends, every stage swappable from the
# command line, e.g. `physgraph run dataset.path=DIR detector=geometric exporter=[json]`.
# Each group's options are the installed plugins (`physgraph plugins` lists them); a
# plugin's config comes from its own dataclass, so a third-party plugin needs no YAML here.
defaults:
  - dataset: scene
  - detector: geometric
  - embedder: color_hist
  - map: gaussian
  - part_segmenter: geometric
  - reasoner: rules
  - exporter: [json, mujoco, urdf, viewer]
  - pipeline_schema  # PipelineParams (physgraph_core/pipeline/params.py): types and choices
  - override hydra/job_logging: physgraph  # physgraph_core/logs.py
  - _self_

# The method's parameters (paper defaults); see physgraph_core/pipeline/params.py.
pipeline:
  association:
    lambda_geo: 0.3
    delta_s: 0.25
  keyframes:
    count: 3
    min_view_change_m: 0.25  # key frames of one object: camera moved this far ...
    min_view_change_deg: 15.0  # ... or turned this much between them
    candidates: 10  # largest-mask views kept per object, to choose the key frames from
    selection: coverage  # coverage: add the views showing the most unseen surface; largest: paper
  mass:
    n_voxels: 64
    model: auto  # auto: shells (the reasoner gives a wall thickness) by surface; voxel: paper
  seed: 0

progress: true

# What `physgraph report SWEEP_DIR` tabulates (dotted metrics.json keys; empty: all).
# The presets in conf/experiment/ name their paper table's columns.
report:
  metrics: []

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: physgraph  # the run log is <run dir>/physgraph.log
    chdir: false
  callbacks:
    # sweep.json over all runs when a multirun ends; lists failed runs (exit code 2)
    sweep_summary:
      _target_: physgraph_core.sweep.SweepSummary
