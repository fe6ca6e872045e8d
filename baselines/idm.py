"""Rule-based reference: CAVs driven like HDVs without noise (IDM, gap acceptance, lane plan).

The decisions come from the simulator's own HDV model (:func:`dynamics.driver_decisions`),
so there is no second copy of it. With discrete actions the IDM acceleration is rounded to
the nearest of the five levels; with continuous actions it is applied as it is (clipped to
``a_max``) with the lane keeper's heading rate. One difference from an HDV: a CAV commits to
a gap only when it passes the yield line, so it re-checks the gap at every step until then.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from roundabout_env.actions import ACCEL_FRACTIONS, discrete_action
from roundabout_env.dynamics import driver_decisions
from roundabout_env.env import Snapshot
from roundabout_env.hdv import lane_keeper
from roundabout_env.kernel_params import kernel_params
from roundabout_env.state import F_E, F_PHI, F_V


class IdmPlanner:
    """Noise-free human-driver model for every CAV."""

    name = "idm"

    def __init__(self) -> None:
        """Create the planner (it has no parameters of its own)."""
        self.last_stats: dict[str, float] = {}

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the planner is deterministic."""
        self.last_stats = {}

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """One action per live agent of ``snapshot``."""
        start = time.perf_counter()
        state, params = snapshot.state, snapshot.params
        accel, request = driver_decisions(state, params)
        a_max = params.dynamics.a_max
        levels = a_max * np.asarray(ACCEL_FRACTIONS)
        kp = kernel_params(params)
        out: dict[str, Any] = {}
        for agent in snapshot.agents:
            slot = snapshot.slot(agent)
            a = float(np.clip(accel[slot], -a_max, a_max))
            if snapshot.action_type == "discrete":
                out[agent] = discrete_action(int(np.argmin(np.abs(levels - a))),
                                             int(request[slot]))
            else:
                f = state.f[:, slot]
                out[agent] = np.array([a, lane_keeper(f[F_E], f[F_PHI], f[F_V], kp),
                                       float(request[slot])], dtype=np.float32)
        self.last_stats = {"wall_time_s": time.perf_counter() - start}
        return out
