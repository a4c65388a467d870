"""Unitree Go2 constants: the one place that holds the robot's numbers.

Values from ``shared/go2_facts.md`` (Unitree's public URDF, as in MuJoCo Menagerie's Go2).
Frame: x forward, y left, z up. Legs FL, FR, RL, RR; per leg hip (abduction, axis x),
thigh (axis y), calf (knee, axis y). Actuator / joint order = FL, FR, RL, RR x (hip, thigh, calf).
"""

from __future__ import annotations

import numpy as np

LEGS = ("FL", "FR", "RL", "RR")
JOINT_TYPES = ("hip", "thigh", "calf")
JOINT_NAMES = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINT_TYPES)
NUM_JOINTS = len(JOINT_NAMES)  # 12
FOOT_NAMES = tuple(f"{leg}_foot" for leg in LEGS)
# Every geom that collides with the ground: the trunk, then per leg its thigh, calf and foot.
COLLISION_GEOMS = (
    "trunk",
    *(f"{leg}_{part}" for leg in LEGS for part in ("thigh_geom", "calf_geom", "foot")),
)

# Leg side sign: +1 for left legs, -1 for right legs; front/rear sign +1 / -1.
LEG_SIDE = np.array([1.0, -1.0, 1.0, -1.0])
LEG_FRONT = np.array([1.0, 1.0, -1.0, -1.0])

# Kinematics (metres).
HIP_OFFSET = np.array(
    [[0.1934, 0.0465, 0.0], [0.1934, -0.0465, 0.0], [-0.1934, 0.0465, 0.0], [-0.1934, -0.0465, 0.0]]
)  # hip joint in base frame
HIP_TO_THIGH_Y = 0.0955  # lateral offset hip axis -> thigh joint (sign = LEG_SIDE)
THIGH_LENGTH = 0.213  # thigh joint -> knee
CALF_LENGTH = 0.213  # knee -> foot centre (foot at (-0.002, 0, -0.213) in calf frame)
FOOT_X_OFFSET = -0.002  # foot centre x offset in the calf frame
FOOT_RADIUS = 0.022

# Joint ranges (rad), per leg in (hip, thigh, calf) order.
HIP_RANGE = (-1.0472, 1.0472)
FRONT_THIGH_RANGE = (-1.5708, 3.4907)
REAR_THIGH_RANGE = (-0.5236, 4.5379)
CALF_RANGE = (-2.7227, -0.83776)
JOINT_LOWER = np.array(
    [HIP_RANGE[0], FRONT_THIGH_RANGE[0], CALF_RANGE[0]] * 2
    + [HIP_RANGE[0], REAR_THIGH_RANGE[0], CALF_RANGE[0]] * 2
)
JOINT_UPPER = np.array(
    [HIP_RANGE[1], FRONT_THIGH_RANGE[1], CALF_RANGE[1]] * 2
    + [HIP_RANGE[1], REAR_THIGH_RANGE[1], CALF_RANGE[1]] * 2
)
TORQUE_LIMIT = np.array([23.7, 23.7, 45.43] * 4)

# Masses (kg).
BASE_MASS = 6.921
HIP_MASS = 0.678
THIGH_MASS = 1.152
CALF_MASS = 0.241352
TOTAL_MASS = BASE_MASS + 4 * (HIP_MASS + THIGH_MASS + CALF_MASS)  # ~15.206

# Poses.
HOME_POSE = np.array([0.0, 0.9, -1.8] * 4)  # feet touch flat ground at base height 0.288
HOME_BASE_HEIGHT = 0.288
DEFAULT_POSE = np.array([0.1, 0.8, -1.5, -0.1, 0.8, -1.5, 0.1, 1.0, -1.5, -0.1, 1.0, -1.5])
SPAWN_HEIGHT = 0.445

# Control (PD position servos).
KP = 20.0
KD = 0.5
# Action scale (rad per unit action) of Escontrela et al.'s AMP code, where the "minimum normalised
# std" floors were set: the floors are rescaled so they keep their size in radians at any
# env.action_scale (the action scale itself is an env config value).
STD_FLOOR_ACTION_SCALE = 0.25
PHYSICS_DT = 0.005
DECIMATION = 6  # 6 x 5 ms = 0.03 s -> 33.3 Hz policy
CONTROL_DT = PHYSICS_DT * DECIMATION

# Joint-type index of each of the 12 joints (0 hip, 1 thigh, 2 calf): used for per-type std floors.
JOINT_TYPE_INDEX = np.array([0, 1, 2] * 4)
JOINT_RANGE = JOINT_UPPER - JOINT_LOWER
