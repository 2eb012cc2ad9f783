"""First-party PhysGraph backends, each registered through the physgraph entry-point group."""
