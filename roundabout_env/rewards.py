"""Per-agent rewards: the interim default and the paper's reward (Sec. III-D).

Interim reward (the env's current default, :func:`interim_rewards`) per CAV and step:

``progress_weight * ds / (v_des dt) - speed_weight * ((v - v_des) / v_des)^2``
``- collision_penalty [on collision] - offroad_penalty [off road] + exit_bonus [on exit]``

where ``ds`` is the distance driven along the lanes in the step (the odometer).

Paper reward (:func:`paper_rewards`), per step from the states before and after it and the
pairwise risks of the safety assessment (``safety.assess`` on the state after the step):

1. Four components per vehicle slot (``[V]``, dimensionless; 0 for a slot that is not active
   at the start of the step): :func:`q_safety`, :func:`q_eff`, :func:`q_comfort`,
   :func:`q_lane`, each documenting its equation and the choices where the paper is
   underspecified. Weights are in :class:`PaperRewardConfig`.
2. The cooperative individual reward ``R_i = (Q_self + lambda_i Q_other) / (1 + lambda_i (N -
   1))`` over a group of ``N`` vehicles (:func:`cooperative_rewards`).
3. Credit over the CAVs by the Shapley value of a pairwise game whose interaction terms are
   the C2C risks (:func:`interaction_matrix`, :mod:`roundabout_env.credit`), or by the
   ``equal`` / ``distance_weighted`` alternatives.

Pair risks come in as plain arrays so this module does not depend on the safety module's
internals: ``pair_i [P]``, ``pair_j [P]`` (vehicle slots, each unordered pair listed once),
``pair_q [P]`` (``Q_cc`` or ``Q_ch`` of the pair, finite, ``>= 0``), ``pair_kind [P]``
(:data:`PAIR_C2C` or :data:`PAIR_C2H`) and ``phi_c2b [V]`` (eq. dc2b, ``<= 0``, ``-inf`` at or
under the C2B limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from roundabout_env.config import Params, _non_negative, _positive, _require
from roundabout_env.credit import CREDIT_METHODS, credit
from roundabout_env.geometry import CF_X, CF_Y, RING
from roundabout_env.shapes import rect_distance
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_ACCEL,
    F_E,
    F_ODOMETER,
    F_PSI,
    F_V,
    F_X,
    F_Y,
    F_YAW_RATE,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    OFFROAD,
    WorldState,
)

PAIR_C2C = 0
"""``pair_kind`` of a CAV-CAV pair (risk ``Q_cc``, eq. qc2c)."""
PAIR_C2H = 1
"""``pair_kind`` of a CAV-HDV pair (risk ``Q_ch``, eq. qc2h)."""

# Rows of reward_components().
C_SAFETY = 0
C_EFF = 1
C_COMFORT = 2
C_LANE = 3
N_COMPONENTS = 4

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
