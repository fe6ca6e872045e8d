"""The default suite's time budget: how many episodes per cell fit in 15 minutes.

The estimate is the sum of the episodes' CPU time divided by the reference machine's cores.
An episode costs ``DECISIONS_PER_EPISODE`` decisions at the planner's assumed latency plus
``EPISODE_OVERHEAD_S`` (env steps with the paper reward and the metrics; measured at 0.04 to
0.07 s for ``idm``, which decides in well under a millisecond); each planner also renders
one Case 2 GIF episode; ``FIXED_S`` covers start-up, compilation and figures. The default
episode count is the largest that keeps the estimate within ``MARGIN`` of the budget for
every planner of the default suite, so the same count is used whichever planners import
on a given machine.

The ``stress`` suite (:data:`roundabout_bench.experiments.SUITES`) is sized from measured
episode wall times instead (:data:`CASE2_EPISODE_S`, :data:`DEMAND_EPISODE_S`):
:func:`stress_estimate` is the suite's wall time on 2 workers, and :data:`STRESS_EPISODES`
and :data:`STRESS_DEMAND_EPISODES` are the episode counts that keep it at about an hour.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from roundabout_bench.experiments import EXPERIMENTS, SUITES

BUDGET_S = 15 * 60.0
"""Wall-time budget of the default suite [s]."""
MARGIN = 0.8
"""Share of the budget the estimate may use (the machine is shared) [-]."""
REFERENCE_CORES = 2
"""Cores of the reference machine (the default suite uses as many workers)."""
DECISIONS_PER_EPISODE = 190
"""Assumed decisions per Case 1 / Case 2 episode (169 to 199 measured for the MCTS)."""
DECISION_S: dict[str, float] = {"mcts-d8": 0.050, "mcts-d3": 0.040, "mcts-baseline": 0.040,
                                "nash": 0.040, "stackelberg": 0.040, "ppo": 0.002,
                                "sac": 0.002, "idm": 0.0005, "ppo+shield": 0.004,
                                "distilled": 0.002, "distilled+shield": 0.004,
                                "mcts-d8-t5": 0.010, "mcts-d8-t10": 0.015,
                                "mcts-d8-t20": 0.025, "mcts-d8-t50": 0.055,
                                "mcts-d8-decoupled": 0.050, "mcts-d8-decentralised": 0.050,
                                "mcts-d8-belief": 0.055, "mcts-d8-hv": 0.050}
"""Assumed mean wall time per decision by planner [s] (``scripts/bench_speed.py planner``
medians with 4 CAVs, 2026-12-14: mcts-d8 about 50 ms, nash and stackelberg about 25 ms with a
p95 of about 75 ms; fewer CAVs are live later in an episode; the shield and the anytime and
mode variants of the MCTS from the 2026-12-21 runs; the distilled policy as PPO)."""
UNKNOWN_DECISION_S = 0.100
"""Assumed wall time per decision of any other planner [s]."""
EPISODE_OVERHEAD_S = 0.1
"""Simulation and metrics per episode, planner excluded [s]."""
GIF_RENDER_S = 3.0
"""Rendering and encoding one GIF, on top of its episode [s]."""
FIXED_S = 60.0
"""Start-up, numba cache loading and figures [s]."""
PAPER_EPISODES = 100
"""Episodes per cell of the paper-size run."""


def episode_cost(planner: str) -> float:
    """Assumed CPU time of one episode of ``planner`` [s]."""
    return DECISIONS_PER_EPISODE * DECISION_S.get(planner, UNKNOWN_DECISION_S) + \
        EPISODE_OVERHEAD_S


def estimate(planners: Sequence[str], cells: int, episodes: int, gifs: bool = True,
             cores: int = REFERENCE_CORES) -> float:
    """Estimated wall time of a run [s].

    Args:
        planners: planner names.
        cells: experiment cells (variants) per planner.
        episodes: episodes per cell.
        gifs: whether one GIF episode per planner is rendered.
        cores: parallel workers.
    """
    per_planner = sum(episode_cost(p) for p in planners)
    gif = sum(episode_cost(p) + GIF_RENDER_S for p in planners) if gifs else 0.0
    return (cells * episodes * per_planner + gif) / cores + FIXED_S


def default_episodes(planners: Sequence[str], cells: int) -> int:
    """Largest episode count per cell whose :func:`estimate` fits ``MARGIN * BUDGET_S``."""
    per_episode = estimate(planners, cells, 1) - estimate(planners, cells, 0)
    room = MARGIN * BUDGET_S - estimate(planners, cells, 0)
    return max(1, math.floor(room / per_episode))


CASE2_EPISODE_S: dict[str, float] = {
    "mcts-d8": 1.86, "mcts-baseline": 2.08, "nash": 2.43,
    "stackelberg": 2.41, "ppo": 0.15, "idm": 0.07}
"""Measured wall time of a Case 2 episode by planner [s] (mean of the second and third of
three episodes, the first compiling; 1 worker on the shared 2-core machine, 2026-12-15)."""
DEMAND_FLOWS = (330.0, 495.0)
"""Arm flows at which :data:`DEMAND_EPISODE_S` was measured [veh/h]."""
DEMAND_EPISODE_S: dict[str, tuple[float, float]] = {
    "mcts-d8": (16.3, 61.8), "mcts-baseline": (17.4, 86.6), "nash": (16.0, 113.4),
    "stackelberg": (14.4, 242.4), "ppo": (0.70, 1.02), "idm": (0.32, 0.97)}
"""Measured wall time of a ``demand`` episode at each of :data:`DEMAND_FLOWS` by planner
[s] (mean of 2 episodes, 1 worker, 2026-12-15). The spread between episodes is large: the
two ``stackelberg`` episodes at 495 veh/h took 47 s and 438 s (the second ran to the time
limit)."""
STRESS_EPISODES = 30
"""Episodes per Case 2 cell of the ``stress`` suite by default (about an hour in all)."""
STRESS_DEMAND_EPISODES = 2
"""Episodes per ``stress-demand`` cell of the ``stress`` suite by default."""


def job_cost(planner: str, scenario: str, flow: float | None) -> float:
    """Expected wall time of one episode of ``planner`` [s].

    Measured costs where there are some (:data:`CASE2_EPISODE_S` for every fixed-count
    scenario, :data:`DEMAND_EPISODE_S` interpolated linearly in the flow, extrapolated
    along the same line above the highest measured flow and held constant below the
    lowest), else :func:`episode_cost`, on ``demand`` scaled by the
    measured ``mcts-d8`` demand cost over its :func:`episode_cost`.

    Args:
        planner: planner name.
        scenario: scenario preset.
        flow: the episode's ``flow`` override [veh/h per arm] (``None``: the preset's 300).
    """
    if scenario == "demand":
        q = 300.0 if flow is None else flow
        known = planner if planner in DEMAND_EPISODE_S else "mcts-d8"
        (q0, q1), (c0, c1) = DEMAND_FLOWS, DEMAND_EPISODE_S[known]
        cost = c1 + (q - q1) * (c1 - c0) / (q1 - q0) if q > q1 else \
            float(np.interp(q, DEMAND_FLOWS, DEMAND_EPISODE_S[known]))
        return cost if known == planner else cost * episode_cost(planner) / episode_cost(known)
    return CASE2_EPISODE_S.get(planner, episode_cost(planner))


def stress_estimate(planners: Sequence[str], episodes: int, demand_episodes: int,
                    cores: int = REFERENCE_CORES) -> float:
    """Estimated wall time of the ``stress`` suite [s] (no GIFs: it has no ``case2`` run).

    Args:
        planners: planner names.
        episodes: episodes per Case 2 cell.
        demand_episodes: episodes per ``demand`` cell.
        cores: parallel workers.
    """
    total = 0.0
    for name in SUITES["stress"]:
        exp = EXPERIMENTS[name]
        n = demand_episodes if exp.scenario == "demand" else episodes
        for variant in exp.variants:
            total += n * sum(job_cost(p, exp.scenario, variant.overrides.get("flow"))
                             for p in planners)
    return total / cores + FIXED_S
