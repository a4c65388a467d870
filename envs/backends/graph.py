"""Moved to ``ampbench.cuda_graph`` (the platform's core: envs and algorithms both use it)."""

from ampbench.cuda_graph import CaptureError, TorchGraph, capture  # noqa: F401
