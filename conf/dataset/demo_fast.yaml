# A preset: the scene-folder reader on every second frame (a quick look at a long scan).
defaults:
  - scene
stride: 2
