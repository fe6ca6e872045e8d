"""Planners: the common agent API, a registry by name, and (issue #4) the MCTS."""

from __future__ import annotations

from baselines.idm import IdmPlanner
from planners.base import Planner
from planners.registry import make, names, register

register("idm", IdmPlanner)

__all__ = ["Planner", "make", "names", "register"]
