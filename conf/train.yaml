# `physgraph train`: fine-tune PerceptionNet (plugins/learned) on the generated `train`
# suite, export model.onnx and its card model.json into the Hydra run folder.
#   physgraph train data.count=40 train.steps=2000
#   physgraph train -m train.lr=1e-3,3e-3            # a sweep; each job has its own folder
#   physgraph train hydra.run.dir=outputs/train/a    # rerun into it: resumes its checkpoint
# Choose on `dev` (metrics.json, what `physgraph report` tabulates); `heldout` is for
# reporting only (eval.heldout=true) and is written to model.json alone.
defaults:
  - override hydra/job_logging: physgraph
  - _self_

data:
  suite: train          # the suite trained on (train; never dev or heldout)
  count: 40             # scenes of the train suite (scene i is the same for every count)
  dir: outputs/suites/${data.suite}  # written here if missing (resumable), else read
  generate: true        # false: only read data.dir; a missing scene is an error
  frames_per_scene: 12  # evenly spaced frames of each scene (null: every stride-th)
  stride: 1             # take every stride-th frame before frames_per_scene picks
  size: 320x240         # working size WxH (the exported model's fixed input size)
  recipe:               # quick runs and tests: replace the suite's frames / image size
    frames: null        # (scenes then go to DIR/<frames>f_<W>x<H>/, never over the suite)
    size: null

# Mirrors plugins/learned/train.py TrainConfig (size comes from data.size, out_dir is the
# Hydra run folder, data_dirs the suite's scenes).
train:
  seed: 0
  steps: 2000           # the length of the lr schedule: a checkpoint resumes only with it
  batch_size: 8
  lr: 2.0e-3
  backbone_lr_mult: 0.3
  weight_decay: 1.0e-4
  warmup_steps: 50
  min_lr_ratio: 0.05
  loss_weights:
    foreground: 1.0
    boundary: 1.0
    offset: 0.1
    part: 1.0
    motion: 1.0
    category: 1.0
  max_pos_weight: 20.0
  augment: true
  num_threads: 2
  checkpoint_every: 100  # steps between checkpoints (0: none, so no resume)
  pretrained: auto      # auto: the installed ImageNet EfficientNet-Lite0; a .pth; null: random
  resume: true          # continue from the run folder's checkpoint.pt
  cache_frames: true
  max_wall_s: null      # stop (checkpointed, model exported, complete=false) after this
  stop_after: null      # end this call after this many more steps; rerun to go on

# Quick pixel metrics of the exported ONNX model (plugins/learned/evaluate.py).
eval:
  dev: true             # a few dev_mj scenes of `dev`: metrics.json and model.json
  dev_scenes: 2
  heldout: false        # report only: model.json "metrics.heldout", never metrics.json
  heldout_scenes: null  # null: all of them
  frames_per_scene: 8
  dir: outputs/suites   # the dev / heldout scenes are written to (or read from) DIR/<suite>
  threads: null         # onnxruntime threads (null: train.num_threads)
  recipe:
    frames: null
    size: null

progress: true

hydra:
  run:
    dir: outputs/train/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/train/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: physgraph  # the run log is <run dir>/physgraph.log
    chdir: false
  callbacks:
    sweep_summary:
      _target_: physgraph_core.sweep.SweepSummary
