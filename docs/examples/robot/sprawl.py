"""A new robot for ampbench's learners: the "sprawl" quadruped (sprawl.xml) as a gymnasium task.

gymnasium's forward-locomotion task of the Ant (reward = forward velocity + alive bonus -
control and contact costs, termination when the torso leaves a height band) runs on any MJCF
with a free-floating torso, so the robot is a model file plus a registration. ampbench reaches
it by id: ``env=gym env.id=sprawl:Sprawl-v0`` makes gymnasium import this module (on
PYTHONPATH) before it builds the env. docs/extending.md, "A new robot".
"""

from pathlib import Path

import gymnasium as gym

XML = Path(__file__).resolve().parent / "sprawl.xml"

if "Sprawl-v0" not in gym.registry:
    gym.register(
        id="Sprawl-v0",
        entry_point="gymnasium.envs.mujoco.ant_v5:AntEnv",
        max_episode_steps=500,
        kwargs={
            "xml_file": str(XML),
            "frame_skip": 2,
            "healthy_z_range": (0.1, 1.0),
            "ctrl_cost_weight": 0.1,
            "include_cfrc_ext_in_observation": False,
        },
    )
