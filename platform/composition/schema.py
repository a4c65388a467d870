"""Top-level typed config schema; registers every group's schema in Hydra's ConfigStore.

Each yaml option of a group starts from its schema (``defaults: [<group>_schema, _self_]``),
so an unknown key or a value of the wrong type fails at composition, naming the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from ampbench.algorithms.config import PPOConfig, ReplayConfig, SACConfig
from ampbench.envs.config import BackendConfig, EnvConfig, MotionConfig, TerrainConfig


@dataclass
class EvalConfig:
    interval: int = 0  # vectorised env steps between deterministic evaluations (0 = off)
    episodes: int = 4  # episodes per evaluation (eval_return = their mean return)
    max_steps: int = 1000  # per-episode cap of an evaluation rollout
    # `ampbench eval`: command schedule [[vx, seconds], ...]; empty = the clips' speeds in order
    schedule: list[Any] = field(
        default_factory=list
    )  # `ampbench eval` commands [[vx, seconds], ...]; [] = the clips' speeds
    seconds_per_command: float = 5.0  # `ampbench eval`: seconds per clip speed when schedule is []
    terrain_level: Optional[int] = (
        None  # `ampbench eval` on waves: level of the rollout; None = the top level (0 on flat)
    )
    terrain_column: Optional[int] = (
        None  # `ampbench eval` on waves: column (wavelength); None = 0, the shortest waves
    )


@dataclass
class BudgetConfig:
    # Wall-clock training seconds, counted across resumes (time stopped does not count); the run
    # ends `completed` with meta.json stopped_by=budget after a final checkpoint and evaluation.
    # With total_env_steps, whichever is reached first ends the run. null = no time limit.
    seconds: Optional[float] = None


@dataclass
class RunConfig:
    # A run folder's lock (run.lock) is stale, and taken over, when its owner's process is gone
    # (same host) or its heartbeat is older than this: keep it above the longest pause between
    # heartbeats (the build, an evaluation) plus the clock skew of hosts sharing the folder.
    lock_stale_s: float = 600.0  # s without a heartbeat before run.lock is stale (docs/run-state.md)
    max_jobs: int = 1000  # most runs one `ampbench run` may expand to (seed=0..N, sweeps)
    allow_changes: bool = False  # resume=true with overrides differing from the stored run's
    # packing a multirun on this machine, one process per run (as a study's study.max_parallel /
    # study.runs_per_gpu); 1 and 1 = Hydra's launcher= as usual
    max_parallel: int = 1  # CPU: runs of one `ampbench run` at once
    runs_per_gpu: int = 1  # CUDA: runs at once per visible card, each pinned to it
    # 0 = auto: OMP_NUM_THREADS when set, else 2 under `ampbench` (builders.torch_threads says why)
    torch_threads: int = 0  # torch intra-op threads of a CPU run (0 = auto: 2, or OMP_NUM_THREADS)


@dataclass
class LogConfig:
    interval: int = 10  # vectorised env steps between metric rows
    checkpoint_interval: int = 50  # vectorised env steps between checkpoints
    progress: bool = True  # live progress bar (``--quiet`` turns it off)
    tensorboard: bool = False  # also write TensorBoard event files into <run>/tensorboard


@dataclass
class LauncherConfig:
    name: str = "local"  # local (one after the other) | joblib (parallel processes) | slurm (submitit)
    n_jobs: int = 2  # joblib: parallel processes
    local_executor: bool = False  # slurm: submitit's local executor (same code path, no cluster)
    partition: Optional[str] = None  # slurm partition
    timeout_min: int = 1440  # slurm / submitit job time limit
    gpus_per_node: int = 1  # slurm: GPUs per job
    cpus_per_task: int = 8  # slurm: CPUs per job
    mem_gb: int = 32  # slurm: memory per job


@dataclass
class Config:
    algo: Any = MISSING  # group: sac_amp (default) | ppo_amp | sac | ppo
    env: EnvConfig = MISSING  # group: go2 (default) | gym (env.id=<gymnasium id>)
    terrain: TerrainConfig = MISSING  # group: flat (default) | wave | wave_curriculum
    motion: MotionConfig = MISSING  # group: walk_trot (default) | walk | trot
    backend: BackendConfig = MISSING  # group: auto (default) | mujoco | mjwarp
    replay: ReplayConfig = MISSING  # group: uniform (default) | prioritized | recent (SAC)
    launcher: LauncherConfig = MISSING  # group: local (default) | joblib | slurm
    scale: str = "full"  # full | cpu (small settings for machines without a GPU); sizes only
    preset: str = "default"  # default (ampbench's settings) | paper (as the paper states them)
    seed: int = 0  # seed=A..B or seed=a,b,c: one run per seed
    total_env_steps: int = 200_000  # transitions (vectorised steps x num_envs) bounding any run
    experiment: str = ""  # runs/<experiment>/; empty = derived from algo, env and time
    runs_dir: str = "runs"  # root folder of all experiments
    run_name: str = ""  # filled in by the launcher from the swept overrides
    init_from: Optional[str] = None  # run or experiment folder to warm-start from
    init_parts: str = "actor"  # actor | all
    resume: bool = False  # continue existing run folders from their last checkpoint
    eval: EvalConfig = field(default_factory=EvalConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    log: LogConfig = field(default_factory=LogConfig)
    run: RunConfig = field(default_factory=RunConfig)
    tags: dict[str, str] = field(default_factory=dict)  # free labels kept in meta.json (sweeps: study, trial)


_GROUP_SCHEMAS = {
    "algo": {"sac_schema": SACConfig, "ppo_schema": PPOConfig},
    "env": {"env_schema": EnvConfig},
    "terrain": {"terrain_schema": TerrainConfig},
    "motion": {"motion_schema": MotionConfig},
    "backend": {"backend_schema": BackendConfig},
    "replay": {"replay_schema": ReplayConfig},
    "launcher": {"launcher_schema": LauncherConfig},
}


def register() -> None:
    """Register the top-level schema and every group schema (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    for group, schemas in _GROUP_SCHEMAS.items():
        for name, node in schemas.items():
            cs.store(group=group, name=name, node=node)
    from ampbench.composition.study_schema import register as register_study

    register_study(cs)  # the `study` group: composed by `ampbench study`, not by runs
