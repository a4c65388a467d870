"""bench_learner and bench_replay produce consistent numbers on a small CPU setup."""

import pytest
from torchrl.envs import Compose, RewardSum, StepCounter, TransformedEnv

from ampbench.algorithms.bench import (
    bench_learner,
    bench_replay,
    compare_prioritized,
    kernel_class,
    kernel_class_times,
)
from ampbench.algorithms.config import MLPConfig, ReplayConfig, SACConfig
from ampbench.algorithms.sac import SACLearner
from ampbench.envs.config import EnvConfig
from ampbench.envs.gym_env import make_gym_env


def test_bench_learner_phases():
    env = TransformedEnv(
        make_gym_env(EnvConfig(name="gym", id="Pendulum-v1"), 4, "cpu", 0),
        Compose(RewardSum(), StepCounter()),
    )
    cfg = SACConfig(
        actor=MLPConfig(hidden=[32]),
        critic=MLPConfig(hidden=[32]),
        batch_size=64,
        warmup_steps=5,
        updates_per_step=2,
    )
    learner = SACLearner(env, cfg, ReplayConfig(capacity=1000), None, seed=0)
    out = bench_learner(learner, seconds=2.0)
    assert out["device"] == "cpu" and out["num_envs"] == 4 and out["iterations"] > 0
    assert out["env_steps_per_s"] == pytest.approx(out["iterations"] * 4 / out["seconds"])
    # two updates per vectorised step after warm-up
    assert out["updates_per_s"] == pytest.approx(2 * out["iterations"] / out["seconds"], rel=1e-6)
    assert set(out["phase_share"]) == {"collect", "sample", "update"}
    assert sum(out["phase_share"].values()) == pytest.approx(1.0)
    assert out["update_ms"] > 0 and out["sample_ms"] > 0


def test_bench_replay_samplers():
    rows = compare_prioritized(capacity=2048, batch_size=256, device="cpu", seconds=0.3)
    assert [r["kind"] for r in rows] == ["uniform", "prioritized", "prioritized"]
    assert [r["sampler"] for r in rows] == ["", "torch", "torchrl"]
    assert rows[0]["update_priority_ms"] == 0 and all(r["update_priority_ms"] > 0 for r in rows[1:])
    one = bench_replay(ReplayConfig(kind="recent", capacity=1000, recent_capacity=100), 64, "cpu", 0.1)
    assert one["batches"] >= 3 and one["sample_ms"] > 0


@pytest.mark.parametrize(
    "name, family",
    [
        # kernel names as an H100 profile of AMP+PPO and AMP+SAC listed them (torch 2.11)
        ("cutlass_80_simt_sgemm_128x128_8x4_nn_align1", "gemm"),
        ("sm80_xmma_gemm_f32f32_f32f32_f32_tn_n_tilesize64x64x8_stage3_warpsize1x4x1_ffma_aligna4", "gemm"),
        ("void cublasLt::splitKreduce_kernel<32, 16, int, float, float>", "gemm"),
        ("triton_per_fused_add_mul_relu_sum_3", "fused_triton"),
        ("kinematics_level_cuda_kernel_forward", "warp_physics"),
        ("Memcpy DtoD (Device -> Device)", "copy_gather"),
        (
            "void at::native::(anonymous namespace)::CatArrayBatchedCopy<float, unsigned int, 2, 64, 64>",
            "copy_gather",
        ),
        ("void at::native::index_elementwise_kernel<128, 4, at::native::gpu_index_kernel>", "copy_gather"),
        (
            "void at::native::(anonymous namespace)::multi_tensor_apply_kernel<FusedAdamMathFunctor<float>>",
            "optimizer",
        ),
        (
            "void at::native::vectorized_elementwise_kernel<4, at::native::GeluCUDAKernelImpl, float>",
            "eager_elementwise",
        ),
        (
            "void at::native::reduce_kernel<512, 1, at::native::ReduceOp<float, at::native::func_wrapper_t>>",
            "eager_elementwise",
        ),
        ("ncclDevKernel_AllReduce_Sum_f32_RING_LL", "other"),
    ],
)
def test_kernel_class_by_name(name, family):
    assert kernel_class(name) == family


def test_kernel_class_times_sums_per_family():
    rows = [
        ("cutlass_80_simt_sgemm", 3.0),
        ("triton_poi_fused_relu_0", 1.5),
        ("cutlass_80_tensorop_s1688gemm", 2.0),
        ("solver_cuda_kernel_forward", 4.0),
    ]
    assert kernel_class_times(rows) == {"gemm": 5.0, "warp_physics": 4.0, "fused_triton": 1.5}
    assert list(kernel_class_times(rows)) == ["gemm", "warp_physics", "fused_triton"]  # largest first
