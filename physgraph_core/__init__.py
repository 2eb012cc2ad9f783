"""PhysGraph core: typed data, stage interfaces, the plugin registry and the pipeline."""

__version__ = "0.1.0"
