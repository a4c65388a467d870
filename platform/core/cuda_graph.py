"""CUDA-graph capture of torch code: the env's task code (:class:`TorchGraph`, ``envs/go2_env.py``)
and, through :func:`capture`, the learners' updates (``algorithms/graphed.py``). In the platform's
core because both folders use it and neither may import the other.

A failed capture is reported by the error that broke it, not by the generic "operation failed due to
a previous error during capture" that ``capture_end`` raises on top of it. With
``AMPBENCH_CAPTURE_TRACE=1`` the driver's capture status is polled after every Python line run during
the capture, so a capture that breaks without a Python error (a stream joined behind torch's back, an
illegal copy inside a library) is located too: the report names the last line before it broke.
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
import traceback
import warnings
from typing import Any, Callable

import torch

# the project root, platform/core/ being two levels down (frames of tests count too)
_PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TRACE_ENV = "AMPBENCH_CAPTURE_TRACE"
_PREVIOUS_ERROR = "previous error during capture"


class CaptureError(RuntimeError):
    """A CUDA graph capture failed; the message names the first error and where it happened."""


def capture(
    fn: Callable[[], Any], generators: tuple = (), stream: torch.cuda.Stream | None = None
) -> tuple[torch.cuda.CUDAGraph, Any]:
    """``(graph, outputs)`` of ``fn()`` captured on ``stream``; raises :class:`CaptureError` on failure.

    ``generators``: non-default generators ``fn`` draws from (they advance on replay only if
    registered). After a failure every CUDA generator involved is made usable again: torch leaves a
    generator whose capture never ended in capture mode, and the next random draw outside a graph
    would fail ("Offset increment outside graph capture").
    """
    graph = torch.cuda.CUDAGraph()
    for g in generators:
        graph.register_generator_state(g)
    tracer = None
    # No cyclic garbage collection while capturing: torch.cuda.graph collects on entry, but a pass
    # triggered mid-capture runs finalisers (of events, streams, library objects) on this thread,
    # whose CUDA calls are illegal during a thread-local capture. Suspected cause of the `recent`
    # replay's capture failing only late in a long GPU test process (docs/results.md); unconfirmed.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        with torch.cuda.graph(graph, stream=stream, capture_error_mode="thread_local"):
            if os.environ.get(TRACE_ENV):
                tracer = _InvalidationTracer(torch.cuda.current_stream())
                sys.settrace(tracer)
            try:
                outputs = fn()
            finally:
                sys.settrace(None)
    except RuntimeError as err:
        _release_generators(generators)
        raise CaptureError(_describe(err, tracer)) from err
    finally:
        if gc_was_enabled:
            gc.enable()
    return graph, outputs


def _describe(err: BaseException, tracer: "_InvalidationTracer | None") -> str:
    first = err
    while _PREVIOUS_ERROR in str(first) and first.__context__ is not None:
        first = first.__context__  # the error raised inside the capture, under capture_end's
    text = f"{type(first).__name__}: {str(first).strip().splitlines()[0]} at {_project_frame(first)}"
    if tracer is not None and tracer.broken_after:
        text += f"; capture broke after {tracer.broken_after}"
    return text


class _InvalidationTracer:
    """``sys.settrace`` hook: the Python line after which the capture stream's status turned invalidated."""

    _INVALIDATED = 2  # cudaStreamCaptureStatusInvalidated / CU_STREAM_CAPTURE_STATUS_INVALIDATED

    def __init__(self, stream: torch.cuda.Stream) -> None:
        self._is_capturing = ctypes.CDLL("libcuda.so.1").cuStreamIsCapturing
        self._stream = ctypes.c_void_p(stream.cuda_stream)
        self._status = ctypes.c_int()
        self._last: list[str] = []
        self.broken_after: str | None = None

    def __call__(self, frame, event, arg):
        if self.broken_after is not None:
            return None
        self._is_capturing(self._stream, ctypes.byref(self._status))
        if self._status.value == self._INVALIDATED:
            self.broken_after = " <- ".join(self._last) or "the start of the capture"
            return None
        if event == "line":
            self._last = [
                f"{os.path.relpath(f.filename)}:{f.lineno}"
                for f in reversed(traceback.extract_stack(frame, limit=3))
            ]
        return self


def _release_generators(generators: tuple) -> None:
    """Fresh generator states (same seed and offset) for the default and registered CUDA generators."""
    gens = [*generators, torch.cuda.default_generators[torch.cuda.current_device()]]
    for g in gens:
        if g.device.type != "cuda" or not hasattr(g, "graphsafe_set_state"):
            continue
        try:
            g.graphsafe_set_state(g.clone_state())  # a cloned state is not in capture mode
        except RuntimeError as err:
            warnings.warn(f"could not restore CUDA generator {g} after a failed capture: {err}")


def warm_up(fn: Callable[[], Any], buffers: list[torch.Tensor], generators: tuple, n: int) -> None:
    """Call ``fn()`` n times, then put ``buffers`` and the ``generators``' states back as they were.

    The generators too: a warm-up's random draws (the masked reset's start states and commands) must
    not shift the stream, or the graphed env would draw other numbers than the eager one from the
    same seed, and a world reset after capture would start elsewhere.
    """
    saved = [b.clone() for b in buffers]
    states = [g.get_state() for g in generators]
    for _ in range(n):
        fn()
    for b, s in zip(buffers, saved):
        b.copy_(s)
    for g, s in zip(generators, states):
        g.set_state(s)


class TorchGraph:
    """Captures ``fn()`` into a torch CUDA graph on first call; later calls replay it.

    ``fn`` must read only tensors with fixed addresses (the simulator's zero-copy views, env buffers
    updated in place) and return a (nested) dict of tensors: those become the graph's static outputs,
    overwritten by each replay, so callers clone what they keep. ``fn``'s in-place updates of
    ``buffers`` run during the warm-up too; they are undone before capture so each replay applies them once,
    and the ``generators`` are put back too (:func:`warm_up`).
    """

    def __init__(
        self,
        fn: Callable[[], dict],
        buffers: list[torch.Tensor],
        warmup: int = 2,
        generators: tuple = (),
        eager: bool = False,
    ):
        self.fn, self.buffers, self.warmup, self.generators = fn, buffers, warmup, tuple(generators)
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs = None
        self.eager = eager

    def _capture(self) -> None:
        side = torch.cuda.Stream()  # warm-up and capture on one stream
        side.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(side):  # compile lazy kernels and settle the allocator before capture
            warm_up(self.fn, self.buffers, self.generators, self.warmup)
        torch.cuda.current_stream().wait_stream(side)
        self.graph, self.outputs = capture(self.fn, self.generators, side)

    def __call__(self) -> dict:
        if self.eager:
            return self.fn()
        if self.graph is None:
            try:
                self._capture()
            except RuntimeError as err:  # e.g. an op that syncs or is not capturable on this torch/driver
                warnings.warn(f"CUDA graph capture of the env's task code failed ({err}); running it eagerly")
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
