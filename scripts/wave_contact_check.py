"""The heightfield contact check of docs/results.md (wave stage): `bench env`'s random actions on flat
and wave.

    python scripts/wave_contact_check.py      # CPU, MuJoCo C, ~1 minute
    python scripts/wave_contact_check.py --backend mjwarp --num-envs 4096   # on a GPU

Prints, per terrain, the mean `feet_contact_forces` term per step and the mean of each step's
largest foot force; on a sound terrain the wave's level 0 (amplitude 0) reads like flat ground.
`wave (hfield)` is the robot on MuJoCo's heightfield prisms (terrain.contact=hfield), `wave` the
default tangent planes on the terrain's surface (envs/surface_planes.py).
"""

import argparse

import torch

from ampbench.envs.bench import action_sequence
from ampbench.envs.config import BackendConfig, EnvConfig, TerrainConfig
from ampbench.envs.go2 import robot
from ampbench.envs.go2.model import SENSOR_FOOT
from ampbench.envs.go2_env import Go2Env
from ampbench.envs.motions.library import MotionLibrary


def main(backend: str = "mujoco", n: int = 64, steps: int = 150) -> None:
    device = torch.device("cuda" if backend == "mjwarp" else "cpu")
    lib = MotionLibrary.from_names(["walk", "trot"], [1.0, 1.0], device, robot.CONTROL_DT)
    terrains = {
        "flat": TerrainConfig(),
        "wave (hfield)": TerrainConfig(name="wave", curriculum=True, contact="hfield"),
        "wave": TerrainConfig(name="wave", curriculum=True),
    }
    for name, terrain in terrains.items():
        env = Go2Env(
            EnvConfig(), terrain, BackendConfig(name=backend), n, motion_lib=lib, device=device, seed=0
        )
        td, term, peak = env.reset(), 0.0, 0.0
        for action in action_sequence("random", steps, n, env.device, seed=0):  # bench env's sequence
            td["action"] = action
            full, td = env.step_and_maybe_reset(td)
            term += full["next", "reward_terms"]["feet_contact_forces"].mean().item() / steps
            peak += env.physics.sensordata[:, SENSOR_FOOT].max().item() / steps
        print(
            f"{name}: feet_contact_forces term {term:.2f} per step, largest foot force {peak:.0f} N per step"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="mujoco", choices=["mujoco", "mjwarp"])
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=150)
    args = parser.parse_args()
    main(args.backend, args.num_envs, args.steps)
