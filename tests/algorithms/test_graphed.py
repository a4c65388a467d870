"""GraphedUpdate and the capture helper: outputs without autograd history, failure reports, and (GPU)
replays that match eager updates, two graphs over shared parameters, recovery after a failed capture."""

from __future__ import annotations

import warnings

import pytest
import torch
from tensordict import TensorDict

from ampbench.algorithms.graphed import GraphedUpdate, detached
from ampbench.core.cuda_graph import _describe

cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")


def test_detached_drops_autograd_history_but_keeps_storage():
    w = torch.ones(3, requires_grad=True)
    loss = (w * 2).sum()
    out = detached({"loss": loss, "td": TensorDict(x=w * 3, batch_size=[]), "n": 4})
    assert out["loss"].grad_fn is None and out["td"]["x"].grad_fn is None and out["n"] == 4
    assert out["loss"].data_ptr() == loss.data_ptr()  # a view: graph replays still update it


def test_capture_report_names_the_error_under_capture_ends():
    try:
        try:
            raise RuntimeError("CUDA error: operation not permitted when stream is capturing")
        finally:
            raise RuntimeError("CUDA error: operation failed due to a previous error during capture")
    except RuntimeError as err:
        text = _describe(err, None)
    assert text.startswith("RuntimeError: CUDA error: operation not permitted when stream is capturing")
    assert "tests/algorithms/test_graphed.py" in text


def test_disabled_update_calls_the_function_directly():
    calls = []
    g = GraphedUpdate(lambda b: calls.append(b) or {"x": b["x"] + 1}, enabled=False)
    out = g(TensorDict(x=torch.ones(2), batch_size=[]))
    assert torch.equal(out["x"], torch.full((2,), 2.0)) and len(calls) == 1 and not g.captured


def _model_and_step(seed: int, graphed: bool):
    torch.manual_seed(seed)
    net = torch.nn.Linear(4, 1).cuda()
    opt = torch.optim.AdamW(net.parameters(), lr=1e-2, capturable=graphed, fused=True)

    def step(batch):
        opt.zero_grad(set_to_none=True)
        loss = (net(batch["x"]) - batch["y"]).square().mean() + 1e-3 * torch.randn((), device="cuda")
        loss.backward()
        opt.step()
        return {"loss": loss}

    return net, step


@pytest.mark.gpu
@cuda
def test_two_graphs_over_shared_parameters_replay_like_eager_on_cuda():
    """Two graphs (as SAC's plain and discriminator updates) over one model, replayed = eager."""
    data = [
        TensorDict(x=torch.randn(32, 4, device="cuda"), y=torch.randn(32, 1, device="cuda"), batch_size=[])
        for _ in range(12)
    ]
    results = []
    for graphed in (False, True):
        net, step = _model_and_step(0, graphed)
        graphs = [GraphedUpdate(step, graphed), GraphedUpdate(lambda b: step(b), graphed)]
        torch.cuda.manual_seed(1)
        with warnings.catch_warnings():
            warnings.filterwarnings("error", message="CUDA graph capture")  # a failed capture warns: fail
            losses = [float(graphs[i % 2](b)["loss"]) for i, b in enumerate(data)]
        assert all(g.captured for g in graphs) == graphed
        results.append((losses, [p.detach().clone() for p in net.parameters()]))
    (l_e, p_e), (l_g, p_g) = results
    assert l_g == pytest.approx(l_e, rel=1e-4, abs=1e-6)
    for a, b in zip(p_e, p_g):
        torch.testing.assert_close(b, a, rtol=1e-4, atol=1e-6)


@pytest.mark.gpu
@cuda
def test_failed_capture_warns_with_its_cause_and_random_draws_still_work_on_cuda():
    def syncing(batch):
        x = batch["x"] * 2
        if float(x.sum()) > 0:  # a host read: not capturable
            x = x + torch.rand(2, device="cuda")
        return {"x": x}

    g = GraphedUpdate(syncing, True, warmup=1)
    b = TensorDict(x=torch.ones(2, device="cuda"), batch_size=[])
    g(b)
    with pytest.warns(UserWarning, match=r"capture of the update failed \(\w+: .*capturing"):
        out = g(b)
    assert not g.captured and out["x"].shape == (2,)
    assert torch.rand(3, device="cuda").shape == (3,)  # the default generator is usable
    assert torch.randperm(5, device="cuda").sort().values.tolist() == [0, 1, 2, 3, 4]
