"""The common agent API every planner and baseline implements.

A planner reads the env's observations and its immutable ``snapshot()`` and returns one
action per live agent, in the env's action space. It keeps statistics of its last decision
in ``last_stats`` (wall time, and whatever else it measures: iterations, nodes, pruned share,
depth reached, ...).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from roundabout_env.env import Snapshot


@runtime_checkable
class Planner(Protocol):
    """What the benchmark, ``run_episode`` and users call."""

    name: str
    last_stats: dict[str, float]

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode; ``seed`` makes a stochastic planner reproducible."""

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """One action per live agent of ``snapshot`` (``snapshot.agents``)."""
