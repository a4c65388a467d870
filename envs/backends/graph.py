"""Replay of torch task code as one CUDA graph (the per-step torch ops would otherwise cost a launch each)."""

from __future__ import annotations

import os
import traceback
import warnings
from typing import Callable

import torch

_PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class TorchGraph:
    """Captures ``fn()`` into a torch CUDA graph on first call; later calls replay it.

    ``fn`` must read only tensors with fixed addresses (the simulator's zero-copy views, env buffers
    updated in place) and return a (nested) dict of tensors: those become the graph's static outputs,
    overwritten by each replay, so callers clone what they keep. ``fn``'s in-place updates of
    ``buffers`` run during the warm-up too; they are undone before capture so each replay applies them once.
    """

    def __init__(self, fn: Callable[[], dict], buffers: list[torch.Tensor], warmup: int = 2,
                 generators: tuple = (), eager: bool = False):
        self.fn, self.buffers, self.warmup, self.generators = fn, buffers, warmup, generators
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs = None
        self.eager = eager

    def _capture(self) -> None:
        saved = [b.clone() for b in self.buffers]
        side = torch.cuda.Stream()
        side.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(side):
            for _ in range(self.warmup):   # compile lazy kernels and settle the allocator before capture
                self.fn()
            for b, s in zip(self.buffers, saved):
                b.copy_(s)
        torch.cuda.current_stream().wait_stream(side)
        self.graph = torch.cuda.CUDAGraph()
        for g in self.generators:      # non-default generators advance on each replay only if registered
            self.graph.register_generator_state(g)
        with torch.cuda.graph(self.graph, capture_error_mode="thread_local"):
            self.outputs = self.fn()

    def __call__(self) -> dict:
        if self.eager:
            return self.fn()
        if self.graph is None:
            try:
                self._capture()
            except RuntimeError as err:   # e.g. an op that syncs or is not capturable on this torch/driver
                warnings.warn(f"CUDA graph capture of the env's task code failed at {_project_frame(err)} ({err}); "
                              "running it eagerly")
                self.eager, self.graph = True, None
                return self.fn()
        self.graph.replay()
        return self.outputs


def _project_frame(err: BaseException) -> str:
    """'file:line in function' of the innermost ampbench frame of err's traceback (where capture broke)."""
    frames = [f for f in traceback.extract_tb(err.__traceback__) if f.filename.startswith(_PACKAGE_ROOT)]
    if not frames:
        return "an unknown place"
    f = frames[-1]
    return f"{os.path.relpath(f.filename, _PACKAGE_ROOT)}:{f.lineno} in {f.name}"
