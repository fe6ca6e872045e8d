"""Mixed-autonomy dual-lane roundabout: simulator core, PettingZoo and Gymnasium envs.

Quick use::

    import roundabout_env
    env = roundabout_env.parallel_env("case2")
    obs, infos = env.reset(seed=0)
"""

from __future__ import annotations

from gymnasium.envs.registration import register

from roundabout_env.config import Params
from roundabout_env.dynamics import Controls, step
from roundabout_env.env import RoundaboutParallelEnv, Snapshot, parallel_env
from roundabout_env.scenarios import PRESETS, initial_state, make_params
from roundabout_env.state import WorldState

GYM_ID = "roundabout_env/Roundabout-v0"

register(id=GYM_ID, entry_point="roundabout_env.gym_env:RoundaboutGymEnv")

__all__ = [
    "GYM_ID",
    "PRESETS",
    "Controls",
    "Params",
    "RoundaboutParallelEnv",
    "Snapshot",
    "WorldState",
    "initial_state",
    "make_params",
    "parallel_env",
    "step",
]
