"""core/cpu_aot: a function's AOTInductor package gives the function's outputs and writes, and is refused
where it cannot (graph breaks, results that are inputs, behaviour that differs from eager)."""

import contextlib

import numpy as np
import pytest
import torch

from ampbench.core import cpu_aot
from ampbench.core.cpu_aot import AotCaptureError, AotFunction


class Task:
    """Persistent buffers changed in place, one of them a strided view of numpy memory (as mjData's
    rows are under the MuJoCo C backend), read and written by a step that also takes an argument."""

    def __init__(self):
        self.rows = np.zeros((4, 7))  # a row: three state numbers, then four others
        self.state = torch.from_numpy(self.rows)[:, :3]  # strides (7, 1): not contiguous
        self.count = torch.zeros(4, dtype=torch.long)
        self.total = torch.zeros(4)
        self.scale = 0.5  # a Python constant, fixed at capture

    def step(self, x: torch.Tensor) -> dict:
        self.state.add_(self.scale * x.to(torch.float64))
        self.count += 1
        self.total += self.state.sum(-1).float()
        s = self.state.float()
        return {
            "obs": torch.cat((s, self.count[:, None].float()), -1),
            "done": (self.total > 1.0)[:, None],
            "terms": {"sq": (s**2).sum(-1), "abs": s.abs().amax(-1)},
            "none": None,
            "constant": 2,  # a number in the result, not an output position
        }

    def twin(self) -> "Task":
        """A Task in the same state, in buffers of its own (a second numpy array)."""
        other = Task()
        other.rows[:] = self.rows
        other.count.copy_(self.count)
        other.total.copy_(self.total)
        return other

    def buffers(self):
        return [self.state.clone(), self.count.clone(), self.total.clone(), self.rows.copy()]


@pytest.fixture(scope="module")
def compiled_task():
    task = Task()
    task.state.copy_(torch.rand(4, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64))
    before = task.buffers()
    fn = AotFunction(task.step, (torch.zeros(4, 3),))
    return task, fn, before


def test_construction_leaves_the_buffers_as_they_were(compiled_task):
    task, _, before = compiled_task
    assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(task.buffers(), before))


def test_the_package_steps_like_the_function_with_new_arguments_each_call(compiled_task):
    """Package and eager from equal buffers, five steps with fresh argument tensors: equal results."""
    task, fn, _ = compiled_task
    eager = task.twin()
    gen = torch.Generator().manual_seed(2)
    for _ in range(5):
        x = torch.rand(4, 3, generator=gen)
        got, want = fn(x), eager.step(x.clone())
        assert got.keys() == want.keys() and got["none"] is None and got["constant"] == 2
        for key in ("obs", "done"):
            torch.testing.assert_close(got[key], want[key])
        torch.testing.assert_close(got["terms"], want["terms"])
    # the writes reached the numpy rows through the strided view, and left the other columns alone
    np.testing.assert_allclose(task.rows, eager.rows, rtol=1e-6)
    assert not task.rows[:, 3:].any()
    assert task.count.tolist() == [5, 5, 5, 5]


def test_an_argument_of_another_layout_is_copied_to_the_captures(compiled_task):
    """The compiled code indexes with the capture's strides and dtype: a transposed float64 argument
    is copied to a contiguous float32 one, not read as if it were one."""
    task, fn, _ = compiled_task
    eager = task.twin()
    x = torch.rand(3, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(5)).t()
    assert not x.is_contiguous()
    torch.testing.assert_close(fn(x)["obs"], eager.step(x.float().contiguous())["obs"])
    with pytest.raises(ValueError, match=r"expected an argument of shape \(4, 3\), got \(3, 4\)"):
        fn(torch.zeros(3, 4))


def test_a_second_build_loads_the_cached_package(compiled_task, monkeypatch):
    task, fn, _ = compiled_task

    def no_compile(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(torch._inductor, "aoti_compile_and_package", no_compile)
    again = AotFunction(task.step, (torch.zeros(4, 3),))
    assert again.package_path == fn.package_path


def test_a_graph_break_is_refused_naming_the_function():
    buf = torch.zeros(3)

    def branchy(x):
        if x.sum().item() > 0:  # a host read: Dynamo breaks the graph here
            buf.add_(x)
        return buf * 2

    with pytest.raises(AotCaptureError, match="branchy cannot be captured whole"):
        AotFunction(branchy, (torch.ones(3),))
    assert not buf.any()  # nothing ran


def test_a_result_that_is_an_input_is_refused():
    buf = torch.zeros(3)

    def passes_through(x):
        buf.add_(x)
        return {"buf": buf}

    with pytest.raises(AotCaptureError, match=r"output of shape \(3,\) is not one of the graph's tensors"):
        AotFunction(passes_through, (torch.ones(3),))


def test_a_package_that_differs_from_eager_is_refused(tmp_path, monkeypatch):
    """A draw from the global generator: the package's numbers are its own, which the check catches."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    buf = torch.zeros(8)

    def draws(x):
        buf.add_(torch.rand(8))
        return buf + x

    with pytest.raises(AotCaptureError, match="draws: the package's output 0 differs from eager"):
        AotFunction(draws, (torch.zeros(8),))
    assert not buf.any()  # the capture's write is undone
    assert list((tmp_path / cpu_aot.CACHE_SUBDIR).glob("*.pt2"))  # compiled, then refused


def _wrapper_code(package_path: str) -> str:
    import zipfile

    with zipfile.ZipFile(package_path) as z:
        (name,) = [n for n in z.namelist() if n.endswith(".wrapper.cpp")]
        return z.read(name).decode()


def _normalise_fn():
    """A function whose normalised rows need their max and sum as scratch buffers."""
    total = torch.zeros(4)

    def normalise(x):
        e = (x - x.amax(-1, keepdim=True)).exp()
        total.add_(e.sum(-1))
        return {"p": e / e.sum(-1, keepdim=True), "top": e.amax(-1)}

    return normalise


def _assert_calls_return_new_tensors(fn):
    x1, x2 = torch.rand(2, 4, 5, generator=torch.Generator().manual_seed(7))
    first = fn(x1)
    kept = {k: v.clone() for k, v in first.items()}
    second = fn(x2)
    for key in first:
        assert first[key].untyped_storage().data_ptr() != second[key].untyped_storage().data_ptr()
        torch.testing.assert_close(first[key], kept[key])  # the second call left the first's results alone
    torch.testing.assert_close(second["p"], torch.softmax(x2, -1))


def test_scratch_lives_on_the_stack_and_each_call_returns_new_tensors(tmp_path, monkeypatch):
    """Scratch on the stack, outputs heap tensors of their own each call (AOTInductor's stack allocation
    alone would hand back the same thread-local tensors, overwritten by the next call)."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))
    fn = AotFunction(_normalise_fn(), (torch.zeros(4, 5),))
    assert "_storage[" in _wrapper_code(fn.package_path)  # scratch buffers declared as stack arrays
    _assert_calls_return_new_tensors(fn)


def test_a_package_returning_the_same_tensors_each_call_is_compiled_without_the_stack(tmp_path, monkeypatch):
    """Stack allocation with its outputs on the stack too (as inductor would do it): the construction's
    guard sees the second call's outputs in the first's storage and compiles a heap-only package."""
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(tmp_path))

    @contextlib.contextmanager
    def outputs_anywhere():
        yield True

    monkeypatch.setattr(cpu_aot, "_outputs_on_the_heap", outputs_anywhere)
    fn = AotFunction(_normalise_fn(), (torch.zeros(4, 5),))
    assert "_storage[" not in _wrapper_code(fn.package_path)
    assert len(list((tmp_path / cpu_aot.CACHE_SUBDIR).glob("*.pt2"))) == 2  # the stack one, then this
    _assert_calls_return_new_tensors(fn)
