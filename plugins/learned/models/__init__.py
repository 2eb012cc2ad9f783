"""The shipped PerceptionNet weights and their model card (package data)."""
