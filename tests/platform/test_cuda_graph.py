"""The capture helper's warm-up (platform/core/cuda_graph.py), on the CPU: capture itself needs CUDA."""

import torch

from ampbench.core.cuda_graph import warm_up


def test_warm_up_leaves_buffers_and_the_random_stream_as_they_were():
    """After the warm-up calls the graphed env must draw what the eager env draws from the same seed."""
    buf, gen = torch.zeros(3), torch.Generator().manual_seed(7)
    calls = []

    def fn():
        buf.add_(1.0)
        calls.append(torch.rand(4, generator=gen))

    warm_up(fn, [buf], (gen,), 2)
    assert len(calls) == 2 and not torch.equal(calls[0], calls[1])  # it really ran and drew twice
    assert torch.equal(buf, torch.zeros(3))
    fresh = torch.Generator().manual_seed(7)
    assert torch.equal(torch.rand(4, generator=gen), torch.rand(4, generator=fresh))
