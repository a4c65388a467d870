"""Replay: uniform storage on device, prioritized sampling and IS weights by hand, recent mixing."""

import pytest
import torch
from tensordict import TensorDict

from ampbench.algorithms.config import ReplayConfig
from ampbench.algorithms.replay import WEIGHT_KEY, Replay, TorchPrioritizedSampler


def _data(n, start=0):
    t = torch.arange(start, start + n, dtype=torch.float32)
    return TensorDict({"t": t, "next": {"x": t.unsqueeze(-1) * 2}}, [n])


@pytest.mark.parametrize("sampler", ["torch", "torchrl"])
def test_prioritized_probabilities_and_is_weights_by_hand(sampler):
    cfg = ReplayConfig(kind="prioritized", capacity=8, alpha=0.5, beta=0.4, priority_eps=0.0, sampler=sampler)
    rb = Replay(cfg, batch_size=20000, device="cpu")
    rb.extend(_data(4))
    rb.update_priority(torch.arange(4), torch.tensor([1.0, 4.0, 9.0, 16.0]))
    torch.manual_seed(0)
    import numpy as np

    np.random.seed(0)
    batch = rb.sample()
    t = batch["t"].long()
    # p^alpha = 1, 2, 3, 4 -> probabilities 0.1, 0.2, 0.3, 0.4
    freq = torch.bincount(t, minlength=4).float() / t.numel()
    torch.testing.assert_close(freq, torch.tensor([0.1, 0.2, 0.3, 0.4]), atol=0.015, rtol=0)
    # IS weight (p_i / p_min)^-beta with p = priority^alpha: item 3 -> 4^-0.4
    w = batch[WEIGHT_KEY]
    expected = torch.tensor([1.0, 2.0, 3.0, 4.0]).pow(-0.4)[t]
    torch.testing.assert_close(w.float(), expected, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(batch["next", "x"].squeeze(-1), batch["t"] * 2)


def test_torch_sampler_new_items_get_max_priority_and_beta_anneals():
    cfg = ReplayConfig(kind="prioritized", capacity=5, alpha=1.0, beta=0.5, beta_steps=10, priority_eps=0.0)
    rb = Replay(cfg, batch_size=4, device="cpu")
    rb.extend(_data(2))
    rb.update_priority(torch.tensor([0, 1]), torch.tensor([3.0, 0.5]))
    rb.extend(_data(2, 2))  # new items take the max priority so far (3)
    torch.testing.assert_close(
        rb.sampler.leaf_values(4), torch.tensor([3.0, 0.5, 3.0, 3.0], dtype=torch.float64)
    )
    assert rb.sampler.total().item() == pytest.approx(9.5) and rb.sampler.min_value().item() == pytest.approx(
        0.5
    )
    rb.set_progress(5)
    assert rb.sampler._beta == pytest.approx(0.75)
    rb.set_progress(50)
    assert rb.sampler._beta == pytest.approx(1.0)


def test_tree_matches_non_power_of_two_and_duplicates():
    s = TorchPrioritizedSampler(10, alpha=1.0, beta=1.0, eps=0.0)
    s.extend(torch.arange(10))
    s.update_priority(torch.tensor([3, 3, 7]), torch.tensor([5.0, 5.0, 2.0]))
    expected = torch.ones(10, dtype=torch.float64)
    expected[3], expected[7] = 5.0, 2.0
    torch.testing.assert_close(s.leaf_values(10), expected)
    assert s.total().item() == pytest.approx(expected.sum().item())


def test_three_level_tree_samples_in_proportion_and_keeps_sum_and_min():
    """5000 items, three descents (64**2 < 5000): frequencies against p / sum by hand."""
    torch.manual_seed(0)
    n = 5000
    s = TorchPrioritizedSampler(n, alpha=1.0, beta=1.0, eps=0.0)
    assert [t.numel() for t in s._sums] == [79 * 64, 2 * 64, 64, 1]  # 79 parents, 2 grandparents, root
    s.extend(torch.arange(n))
    p = torch.rand(n, dtype=torch.float64) ** 4  # skewed, some near zero
    p[[17, 4097]] = 0.0
    s.update_priority(torch.arange(n), p)
    assert s.total().item() == pytest.approx(p.sum().item(), rel=1e-12)
    assert s.min_value().item() == 0.0
    idx, _ = s.sample(range(n), 400_000)
    freq = torch.bincount(idx, minlength=n).double() / idx.numel()
    expected = p / p.sum()
    assert freq[[17, 4097]].sum() == 0  # zero priority is never drawn
    heavy = expected > 1e-3  # items with >= 400 expected draws
    torch.testing.assert_close(freq[heavy], expected[heavy], rtol=0.2, atol=0)
    # block totals (64 items each): tighter, many draws each
    blocks = torch.arange(n) // 64
    fb = torch.zeros(blocks.max() + 1, dtype=torch.float64).index_add_(0, blocks, freq)
    eb = torch.zeros_like(fb).index_add_(0, blocks, expected)
    torch.testing.assert_close(fb, eb, rtol=0.05, atol=2e-4)


@pytest.mark.parametrize("only", [0, 63, 64, 4999])
def test_tree_draws_the_single_positive_item_at_block_edges(only):
    s = TorchPrioritizedSampler(5000, alpha=1.0, beta=1.0, eps=0.0)
    s.extend(torch.arange(5000))
    s.update_priority(torch.arange(5000), (torch.arange(5000) == only).double())
    idx, _ = s.sample(range(5000), 10_000)
    assert torch.all(idx == only)


def test_sampler_state_round_trip():
    a = TorchPrioritizedSampler(300, alpha=0.7, beta=0.5)
    a.extend(torch.arange(300))
    a.update_priority(torch.arange(0, 300, 7), torch.linspace(0.1, 5.0, 43))
    b = TorchPrioritizedSampler(300, alpha=0.7, beta=0.5)
    b.load_state_dict(a.state_dict())
    torch.manual_seed(3)
    ia, wa = a.sample(range(300), 64)
    torch.manual_seed(3)
    ib, wb = b.sample(range(300), 64)
    assert torch.equal(ia, ib) and torch.equal(wa[WEIGHT_KEY], wb[WEIGHT_KEY])
    assert b.total() == a.total() and b._max_priority == a._max_priority


def test_recent_mixing_ratio():
    cfg = ReplayConfig(kind="recent", capacity=1000, recent_capacity=10, recent_fraction=0.25)
    rb = Replay(cfg, batch_size=400, device="cpu")
    for chunk in range(10):
        rb.extend(_data(100, 100 * chunk))
    assert rb.recent_batch == 100 and len(rb) == 1000 and len(rb.recent) == 10
    torch.manual_seed(0)
    total_newest = 0
    for _ in range(20):
        t = rb.sample()["t"]
        assert t.shape == (400,)
        # the first 100 rows come from the recent store: only the newest 10 transitions (990..999)
        assert torch.all(t[:100] >= 990)
        total_newest += int((t[100:] >= 990).sum())
    # the main store is uniform over 1000 items: 1 % of its 300 rows per batch are among the newest 10
    assert total_newest / (20 * 300) == pytest.approx(0.01, abs=0.01)


def test_sample_batches_keep_each_batchs_mix_and_see_new_priorities():
    recent = Replay(
        ReplayConfig(kind="recent", capacity=1000, recent_capacity=10, recent_fraction=0.25), 400, "cpu"
    )
    for chunk in range(10):
        recent.extend(_data(100, 100 * chunk))
    torch.manual_seed(0)
    batches = list(recent.sample_batches(20))  # one draw per store for all 20 batches
    assert len(batches) == 20
    for b in batches:
        assert b["t"].shape == (400,) and torch.all(b["t"][:100] >= 990)
    newest = sum(int((b["t"][100:] >= 990).sum()) for b in batches)
    assert newest / (20 * 300) == pytest.approx(0.01, abs=0.01)
    assert len({tuple(b["t"][:5].tolist()) for b in batches}) == 20  # distinct draws, not one batch repeated
    # prioritized: each batch is drawn after the previous update (priority 0 for all but item 3)
    per = Replay(ReplayConfig(kind="prioritized", capacity=8, sampler="torch", priority_eps=0.0), 16, "cpu")
    per.extend(_data(8))
    for i, b in enumerate(per.sample_batches(2)):
        if i == 1:
            assert torch.all(b["t"] == 3)
        per.update_priority(torch.arange(8), (torch.arange(8) == 3).float())


@pytest.mark.parametrize("kind", ["uniform", "prioritized", "recent"])
def test_state_dict_contents_round_trip(kind):
    cfg = ReplayConfig(kind=kind, capacity=8, recent_capacity=3, recent_fraction=0.5)
    a = Replay(cfg, 4, "cpu")
    a.extend(_data(6))
    a.extend(_data(6, 6))  # wraps around: cursor 4
    if kind == "prioritized":
        a.update_priority(torch.arange(8), torch.arange(1.0, 9.0))
    state = a.state_dict(with_contents=True)
    b = Replay(cfg, 4, "cpu")
    b.load_state_dict(state)
    assert len(b) == 8 and b.main._writer._cursor == a.main._writer._cursor
    torch.manual_seed(1)
    sa = a.sample()
    torch.manual_seed(1)
    sb = b.sample()
    torch.testing.assert_close(sa["t"], sb["t"])
    assert "main" not in a.state_dict(with_contents=False)


def test_auto_sampler_picks_by_device():
    from torchrl.data.replay_buffers import PrioritizedSampler

    rb = Replay(ReplayConfig(kind="prioritized", capacity=16, sampler="auto"), 4, "cpu")
    assert isinstance(rb.sampler, PrioritizedSampler)
    with pytest.raises(ValueError, match="sampler"):
        Replay(ReplayConfig(kind="prioritized", capacity=16, sampler="gpu"), 4, "cpu")
