"""The ``learned`` grounding backend: a small RGB-D network conditioned on frozen MiniLM text embeddings.

``model`` (the network), ``samples`` (concept masks from the simulator, for training only),
``trainer`` (resumable, deterministic training), ``checkpoint`` (sealed safetensors files),
``grounder`` (inference with caches), ``backend`` (the registered vision-only backend).
"""
