"""Per-agent rewards.

Until the paper's reward (Sec. III-D) lands, the default is a documented interim reward per
CAV and step:

``progress_weight * ds / (v_des dt) - speed_weight * ((v - v_des) / v_des)^2``
``- collision_penalty [on collision] - offroad_penalty [off road] + exit_bonus [on exit]``

where ``ds`` is the distance driven along the lanes in the step (the odometer).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from roundabout_env.config import Params
from roundabout_env.state import COLLIDED, EXITED, F_ODOMETER, F_V, I_STATUS, OFFROAD


def reward_weights(params: Params) -> np.ndarray:
    """The ``[6]`` float64 weights :func:`interim_rewards` reads.

    Progress weight, speed weight, collision penalty, off-road penalty, exit bonus and
    ``v_des * dt``.
    """
    rc = params.reward
    d = params.dynamics
    return np.array([rc.progress_weight, rc.speed_weight, rc.collision_penalty,
                     rc.offroad_penalty, rc.exit_bonus, d.v_des * d.dt])


@njit(cache=True)
def interim_rewards(f_before: np.ndarray, i_before: np.ndarray, f_after: np.ndarray,
                    i_after: np.ndarray, slots: np.ndarray, weights: np.ndarray,
                    v_des: float) -> np.ndarray:
    """Interim reward of each slot in ``slots`` for one step.

    Args:
        f_before: float state at the start of the step.
        i_before: int state at the start of the step.
        f_after: float state at its end.
        i_after: int state at its end.
        slots: ``[A]`` vehicle slots of the agents.
        weights: :func:`reward_weights`.
        v_des: desired speed [m/s].

    Returns:
        ``[A]`` float64 rewards.
    """
    out = np.empty(slots.shape[0])
    for a in range(slots.shape[0]):
        v = slots[a]
        ds = f_after[F_ODOMETER, v] - f_before[F_ODOMETER, v]
        err = (f_after[F_V, v] - v_des) / v_des
        r = weights[0] * ds / weights[5] - weights[1] * err * err
        status = i_after[I_STATUS, v]
        if status != i_before[I_STATUS, v]:
            if status == COLLIDED:
                r -= weights[2]
            elif status == OFFROAD:
                r -= weights[3]
            elif status == EXITED:
                r += weights[4]
        out[a] = r
    return out
