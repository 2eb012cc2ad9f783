"""Learned perception: per-pixel training targets, model, training and export (issue 16)."""
