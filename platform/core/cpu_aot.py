"""Ahead-of-time compiled CPU task code: a function captured whole by Dynamo, compiled by AOTInductor
and called straight through AOTInductor's C++ runner (the env's ``backend.compile``, envs/go2_env.py).

Why not ``torch.compile`` alone: at 16-64 CPU worlds a compiled post-step call took ~130 us, and its
fused C++ kernel 7 of them. The rest is Python run on every call: Dynamo's guards and frame,
AOTAutograd's runtime wrapper, and inductor's Python wrapper allocating each buffer (issue 30). An
AOTInductor package's C++ runner does that work in a few microseconds. Its Python front end
(``AOTICompiledModel.__call__``) flattens and checks every input with pytree, ~30 us more, so this
module calls the runner's ``run`` with an input list kept from the capture.

The contract is that of a CUDA graph (core/cuda_graph.py): the function's tensors other than its
arguments are buffers that live as long as it and change in place only, and the Python values it
reads (config, shapes, flags) are fixed at capture. Nothing checks either at call time.

Scratch buffers live on the stack (AOTInductor's ``allow_stack_allocation``): each heap tensor the
runner makes costs a malloc, a TensorImpl and a free, and the 16-world step tail made 37 of them
besides its 26 new outputs (a call alone 47 against 84 us, issue 30). The outputs stay on the heap, new
each call (:func:`_outputs_on_the_heap`, with no buffer reuse; a package whose two calls return the
same storage is compiled again without the stack).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import tempfile
import types
from typing import Any, Callable

import torch
import torch.utils._pytree as pytree

log = logging.getLogger(__name__)
CACHE_SUBDIR = "ampbench_aot"  # under inductor's cache directory (TORCHINDUCTOR_CACHE_DIR)
CHECK_TOLERANCE = dict(atol=1e-5, rtol=1e-5)  # package against eager, one call: float rounding only
STACK_OPTION = "aot_inductor.allow_stack_allocation"


class AotCaptureError(RuntimeError):
    """The function cannot run as one AOTInductor package of persistent tensors (see the message)."""


class AotFunction:
    """``fn(*args)`` as an AOTInductor package, for tensor (or None) arguments of fixed shapes.

    Built from one real call of ``fn(*args)`` whose writes are undone afterwards. The package's own
    first call, run from the same state, must give that call's outputs and writes, or construction
    fails; its writes are undone too. Packages are cached on disk by the graph's code and its
    inputs' layouts, so a later process (another seed, a sweep's next trial) loads instead of compiling.
    """

    def __init__(self, fn: Callable[..., Any], args: tuple = (), options: dict | None = None):
        self.name = getattr(fn, "__qualname__", repr(fn))
        gm, inputs, before, outputs, result = _capture(fn, args, self.name)
        leaves, spec = pytree.tree_flatten(result)
        # tensors by their graph output position; other leaves (None, numbers) are constants, boxed
        out_index = iter(
            [_position(x, outputs, "output", self.name) if _is_tensor(x) else (x,) for x in leaves]
        )
        self._build = _builder(spec, out_index, self.name)
        # the arguments take their graph positions on each call; every other input is a standing buffer
        self._arg_pos = [None if a is None else _position(a, inputs, "argument", self.name) for a in args]
        self._arg_layout = [None if a is None else _layout(a) for a in args]
        self._inputs = list(inputs)
        after = [x.clone() for x in inputs]
        _restore(inputs, before)
        options = dict(options or {})
        self.package_path = _package(gm, inputs, options, self.name, stack=True)
        self._run = _load(self.package_path)
        if not _returns_new_tensors(self._run, inputs, before):
            # the guard behind _outputs_on_the_heap: an output placed in reused stack memory
            log.info("%s: a stack-allocated output came back twice; compiled again off the stack", self.name)
            self.package_path = _package(gm, inputs, options, self.name, stack=False)
            self._run = _load(self.package_path)
        try:
            _check(self.name, self._run(self._inputs), outputs, inputs, after)
        finally:
            _restore(inputs, before)

    def __call__(self, *args) -> Any:
        inputs = self._inputs
        for pos, layout, a in zip(self._arg_pos, self._arg_layout, args):
            if pos is not None:
                # the compiled code indexes with the capture's strides and dtype: other layouts are copied
                inputs[pos] = a if _layout(a) == layout else _as_layout(a, layout)
        return self._build(self._run(inputs))


def _builder(spec: pytree.TreeSpec, out_index, name: str) -> Callable[[list], Any]:
    """A function from the runner's flat outputs to ``fn``'s result structure (dicts, tuples, lists).

    ``pytree.tree_unflatten`` walks the spec on every call, ~25 us for the post-step's 19 tensors;
    these closures only index and build.
    """
    if spec.is_leaf():
        i = next(out_index)
        if isinstance(i, tuple):  # a constant leaf
            value = i[0]
            return lambda flat: value
        return lambda flat: flat[i]
    children = spec.children() if hasattr(spec, "children") else spec.children_specs  # torch < 2.12
    kids = [_builder(c, out_index, name) for c in children]
    if spec.type is dict:
        keys = list(spec.context)
        return lambda flat: {k: b(flat) for k, b in zip(keys, kids)}
    if spec.type in (tuple, list):
        kind = spec.type
        return lambda flat: kind(b(flat) for b in kids)
    if spec.type is type(None):
        return lambda flat: None
    raise AotCaptureError(f"{name}: results of type {spec.type.__name__} are not supported")


def _call(fn, *args):
    return fn(*args)


def _capture(fn, args, name: str) -> tuple[torch.fx.GraphModule, list, list, list, Any]:
    """(graph, its inputs, their values before the call, its outputs, ``fn``'s result) of one call.

    Dynamo's frame returns the graph's own output tensors, so the result's tensors are matched to
    the graph's outputs by identity; a result tensor that is none of them is refused.
    """
    records: list[dict] = []

    def backend(gm, example_inputs):
        def run(*xs):
            records.append({"gm": gm, "inputs": list(xs), "before": [_clone(x) for x in xs]})
            records[-1]["outputs"] = list(gm(*xs))
            return records[-1]["outputs"]

        return run

    # A fresh code object per capture: Dynamo caches compiled frames on their code object, and a frame
    # compiled for an earlier env whose guards pass would run without calling this backend.
    frame = types.FunctionType(_call.__code__.replace(), _call.__globals__, f"aot_capture_{name}")
    compiled = torch.compile(frame, backend=backend, fullgraph=True, dynamic=False)
    try:
        result = compiled(fn, *args)
    except Exception as err:  # fullgraph: a graph break or an untraceable call (a generator, a host read)
        raise AotCaptureError(f"{name} cannot be captured whole: {str(err).strip().splitlines()[0]}") from err
    if len(records) != 1:
        raise AotCaptureError(f"{name}: expected one captured graph, got {len(records)}")
    rec = records[0]
    for x in rec["inputs"]:
        if not isinstance(x, torch.Tensor):
            raise AotCaptureError(f"{name}: graph input {x!r} is not a tensor")
    return rec["gm"], rec["inputs"], rec["before"], rec["outputs"], result


def _layout(x: torch.Tensor) -> tuple:
    return x.shape, x.stride(), x.dtype, x.device


def _as_layout(x: torch.Tensor, layout: tuple) -> torch.Tensor:
    shape, stride, dtype, device = layout
    if x.shape != shape:
        raise ValueError(f"expected an argument of shape {tuple(shape)}, got {tuple(x.shape)}")
    return torch.empty_strided(shape, stride, dtype=dtype, device=device).copy_(x)


def _is_tensor(x) -> bool:
    return isinstance(x, torch.Tensor)


def _clone(x):
    return x.clone() if isinstance(x, torch.Tensor) else x


def _restore(inputs: list[torch.Tensor], values: list[torch.Tensor]) -> None:
    with torch.no_grad():
        for x, v in zip(inputs, values):
            x.copy_(v)


def _position(x, pool: list, what: str, name: str) -> int:
    for i, y in enumerate(pool):
        if y is x:
            return i
    raise AotCaptureError(f"{name}: {what} of shape {tuple(x.shape)} is not one of the graph's tensors")


def _check(name: str, got: list, outputs: list, inputs: list, after: list) -> None:
    """The package's first call against the captured call: same outputs, same writes to the inputs."""
    if len(got) != len(outputs):
        raise AotCaptureError(f"{name}: the package returned {len(got)} outputs, the graph {len(outputs)}")
    for what, xs, ys in (("output", got, outputs), ("write to input", inputs, after)):
        for i, (x, y) in enumerate(zip(xs, ys)):
            try:
                torch.testing.assert_close(x, y, **CHECK_TOLERANCE, equal_nan=True)
            except AssertionError as err:
                msg = str(err).strip().splitlines()[0]
                raise AotCaptureError(f"{name}: the package's {what} {i} differs from eager: {msg}") from err


def _load(path: str) -> Callable[[list], list]:
    return torch._inductor.aoti_load_package(path).loader.run


def _returns_new_tensors(run: Callable[[list], list], inputs: list, before: list) -> bool:
    """Whether two calls from the same state return outputs in storage of their own (outputs that
    are inputs excepted); the inputs are restored after each call."""
    try:
        first = run(inputs)
        _restore(inputs, before)
        second = run(inputs)
    finally:
        _restore(inputs, before)
    owned = {x.untyped_storage().data_ptr() for x in inputs}
    ptrs = [(a.untyped_storage().data_ptr(), b.untyped_storage().data_ptr()) for a, b in zip(first, second)]
    return not any(p == q and p != 0 and p not in owned for p, q in ptrs)  # 0: an empty tensor's


def _package(gm: torch.fx.GraphModule, inputs: list, options: dict, name: str, stack: bool) -> str:
    """Path of the AOTInductor package of ``gm`` for ``inputs``' layouts: cached, else compiled
    (``stack``: its scratch buffers on the stack where this torch allows it)."""
    folder = os.path.join(_inductor_cache_dir(), CACHE_SUBDIR)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"{_graph_key(gm, inputs, options, stack)}.pt2")
    if os.path.exists(path):
        return path
    log.info("compiling %s ahead of time with AOTInductor (once per graph and size)", name)
    program = torch.export.export(gm, tuple(_like(x) for x in inputs), strict=False)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".pt2", dir=folder)
    os.close(fd)
    try:
        with _outputs_on_the_heap() as heap_outputs:
            on_stack = stack and heap_outputs
            # no reuse of buffers (freed or in place): an output put in a scratch buffer would be on the stack
            reuse = {"allow_buffer_reuse": not on_stack, "inplace_buffers": not on_stack}
            configs = {STACK_OPTION: on_stack, **reuse, **options}
            torch._inductor.aoti_compile_and_package(program, package_path=tmp, inductor_configs=configs)
        os.replace(tmp, path)  # atomic: processes compiling one graph at once each publish a whole file
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


@contextlib.contextmanager
def _outputs_on_the_heap():
    """Within it, AOTInductor's stack allocation places no graph output on the stack; yields whether
    stack allocation is safe to turn on (False where this torch's code generator differs).

    Inductor would stack-allocate outputs too and return them as thread-local tensors that every call
    overwrites: step k's reward would become step k+1's under the replay buffer's hands. There is no
    option for scratch-only stack allocation, so its per-buffer test is narrowed here while a package
    compiles; an output that reuses a scratch buffer would still land on the stack, hence no buffer
    reuse in these packages, and the construction's two-call guard (tests/platform/test_cpu_aot.py).
    """
    wrapper_class, V = _array_ref_wrapper()
    allowed = getattr(wrapper_class, "can_stack_allocate_buffer", None)
    if allowed is None:
        yield False
        return

    def scratch_only(wrapper, buffer) -> bool:
        return buffer.get_name() not in V.graph.get_output_names() and allowed(wrapper, buffer)

    wrapper_class.can_stack_allocate_buffer = scratch_only
    try:
        yield True
    finally:
        wrapper_class.can_stack_allocate_buffer = allowed


def _array_ref_wrapper() -> tuple[type | None, Any]:
    """Inductor's stack-allocating CPU wrapper class and its ``V`` (None, None where not found)."""
    try:
        from torch._inductor.codegen.cpp_wrapper_cpu_array_ref import CppWrapperCpuArrayRef
        from torch._inductor.virtualized import V
    except ImportError:
        return None, None
    return CppWrapperCpuArrayRef, V


def _like(x: torch.Tensor) -> torch.Tensor:
    """A copy of ``x`` with its shape, strides and dtype, in memory torch owns.

    Export fails to trace writes into inputs whose storage numpy owns (the MuJoCo C backend's state
    arrays); and ``clone`` would make the strided views of mjData's rows contiguous, while the
    compiled code indexes with the strides it was traced with.
    """
    return _as_layout(x, _layout(x))


def _inductor_cache_dir() -> str:
    from torch._inductor.runtime.cache_dir_utils import cache_dir

    return cache_dir()


def _graph_key(gm: torch.fx.GraphModule, inputs: list, options: dict, stack: bool) -> str:
    """Hash of what the compiled code depends on: the graph's code (its Python constants included),
    the inputs' shapes, strides and dtypes, the options, torch, and the CPU's vector instructions."""
    if any(node.op == "get_attr" for node in gm.graph.nodes):
        raise AotCaptureError("the captured graph holds tensor constants, which its code does not show")
    from torch._inductor.cpu_vec_isa import pick_vec_isa

    layout = [(tuple(x.shape), x.stride(), str(x.dtype)) for x in inputs]
    codegen = "scratch on the stack, outputs on the heap, no reuse of buffers" if stack else "all on the heap"
    machine = (torch.__version__, str(pick_vec_isa()), platform.machine())
    text = repr((gm.code, layout, sorted(options.items()), codegen, machine))
    return hashlib.sha256(text.encode()).hexdigest()[:32]
