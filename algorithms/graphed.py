"""A whole gradient update (losses, backward, clipping, optimiser steps, target update) as one CUDA graph."""

from __future__ import annotations

import warnings
from typing import Callable

import torch
from tensordict import TensorDictBase

from ampbench.core.cuda_graph import capture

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

    Outputs come back detached: a captured graph's outputs live as long as the graph, and with their
    autograd history they would keep each parameter's gradient accumulator alive, tied to this
    capture's stream; another graph's capture over the same parameters (SAC has two) would then
    synchronise with that stream mid-capture, which can invalidate it. Warm-up and capture share one
    stream for the same reason (with a new stream per warm-up call, torch warned of exactly this
    mismatch on an H100).
    """

    def __init__(self, fn: UpdateFn, enabled: bool, warmup: int = 3, generators: tuple = ()) -> None:
        self.fn, self.enabled, self.warmup, self.generators = fn, enabled, int(warmup), tuple(generators)
        self.static: TensorDictBase | None = None
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs: dict | None = None
        self.calls = 0
        self._stream: torch.cuda.Stream | None = None

    @property
    def captured(self) -> bool:
        return self.graph is not None

    @property
    def used(self) -> bool:
        """Called at least once (a learner may never need one of its graphs, e.g. PPO's plain minibatch
        when AMP steps the discriminator on every minibatch)."""
        return self.calls > 0  # counted up to and including the capturing call

    def __call__(self, batch: TensorDictBase) -> dict:
        if not self.enabled:
            return self.fn(batch)
        if self.static is None:
            self.static = batch.clone()  # fixed addresses for the graph's inputs
        else:
            self.static.update_(batch)
        if self.graph is None:
            self.calls += 1
            if self.calls <= self.warmup:
                return self._on_side_stream()
            try:
                self._capture()
            except RuntimeError as err:  # an op that syncs or cannot be captured on this torch/driver
                warnings.warn(
                    f"CUDA graph capture of the update failed ({err}); updating eagerly from now on"
                )
                self.enabled, self.graph = False, None
                return self.fn(batch)
        self.graph.replay()
        return self.outputs

    def _side_stream(self) -> torch.cuda.Stream:
        if self._stream is None:
            self._stream = torch.cuda.Stream()
        return self._stream

    def _on_side_stream(self) -> dict:
        side = self._side_stream()
        side.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(side):
            out = detached(self.fn(self.static))
        torch.cuda.current_stream().wait_stream(side)
        return out

    def _capture(self) -> None:
        # no stream joins: torch.cuda.graph synchronises the device on entry, and capture runs nothing
        self.graph, self.outputs = capture(
            lambda: detached(self.fn(self.static)), self.generators, self._side_stream()
        )


def captured_of(graphs: dict[str, GraphedUpdate]) -> dict[str, bool]:
    """``{name: captured}`` for the graphs that were used (what ``Learner.cuda_graphs`` reports)."""
    return {name: g.captured for name, g in graphs.items() if g.used}


def detached(out):
    """``out`` (a tensor, TensorDict or dict of them) without autograd history."""
    if isinstance(out, torch.Tensor | TensorDictBase):
        return out.detach()
    if isinstance(out, dict):
        return {k: detached(v) for k, v in out.items()}
    return out
