"""Helpers that plugins share and the method itself does not use: per-pixel feature
pooling for embedders (``features``) and pixel segmentation by edges and colour for the
geometric detector and part segmenters (``segmentation``). A third-party backend may use
them; the pipeline never imports them."""
