"""A whole gradient update (losses, backward, clipping, optimiser steps, target update) as one CUDA graph."""

from __future__ import annotations

import warnings
from typing import Callable

import torch
from tensordict import TensorDictBase

UpdateFn = Callable[[TensorDictBase], dict]


class GraphedUpdate:
    """Calls ``fn(batch)``; on CUDA, from the ``warmup + 1``-th call on, as a replay of a captured graph.

    Why: at the paper's batch (16384) one SAC update is several hundred kernels, and launching them
    one by one from Python costs about as much as running them; a replay launches them at once.
    (``torch.compile(mode="reduce-overhead")`` graphs the losses only, not backward's optimiser steps.)

    Each call copies ``batch`` into static input buffers (same keys and shapes every call) and returns
    the graph's static outputs, which the next call overwrites: callers copy what they keep. The
    warm-up calls are real updates, run eagerly on a side stream so that lazy state (optimiser
    moments, cuBLAS workspaces, autograd buffers) exists before capture. ``fn`` must update state in
    place (parameters, ``capturable`` optimisers, normalisers), make no host syncs and draw random
    numbers from the default generator or from ``generators``. If capture fails, a warning names the
    error and every later call runs eagerly.
    """

    def __init__(self, fn: UpdateFn, enabled: bool, warmup: int = 3, generators: tuple = ()) -> None:
        self.fn, self.enabled, self.warmup, self.generators = fn, enabled, int(warmup), tuple(generators)
        self.static: TensorDictBase | None = None
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs: dict | None = None
        self.calls = 0

    @property
    def captured(self) -> bool:
        return self.graph is not None

    def __call__(self, batch: TensorDictBase) -> dict:
        if not self.enabled:
            return self.fn(batch)
        if self.static is None:
            self.static = batch.clone()         # fixed addresses for the graph's inputs
        else:
            self.static.update_(batch)
        if self.graph is None:
            self.calls += 1
            if self.calls <= self.warmup:
                return self._on_side_stream()
            try:
                self._capture()
            except RuntimeError as err:   # an op that syncs or cannot be captured on this torch/driver
                warnings.warn(f"CUDA graph capture of the update failed ({err}); updating eagerly from now on")
                self.enabled, self.graph = False, None
                return self.fn(batch)
        self.graph.replay()
        return self.outputs

    def _on_side_stream(self) -> dict:
        side = torch.cuda.Stream()
        side.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(side):
            out = self.fn(self.static)
        torch.cuda.current_stream().wait_stream(side)
        return out

    def _capture(self) -> None:
        graph = torch.cuda.CUDAGraph()
        for g in self.generators:   # a non-default generator advances on each replay only if registered
            graph.register_generator_state(g)
        with torch.cuda.graph(graph, capture_error_mode="thread_local"):
            self.outputs = self.fn(self.static)
        self.graph = graph
