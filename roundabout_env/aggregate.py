"""Pool per-episode metric summaries (``metrics.summarize``) into run-level figures."""

from __future__ import annotations

from typing import Any

import numpy as np


def _mean(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def aggregate(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Run-level figures over episode summaries.

    With CAVs in the scenario the figures are the CAVs' (collision = an episode with a
    collision involving a CAV; PET events involving a CAV); without, every vehicle's.

    Returns:
        ``episodes``; ``collision_rate`` (share of episodes with a collision);
        ``pet_events``, ``pet_violations`` and ``pet_violation_rate`` (pooled: violations /
        conflict events, ``None`` without events); ``exit_share`` (pooled share of the
        vehicles that entered and left at their exit); ``cav_exit_share``;
        ``avg_speed`` [m/s] and ``mean_deviation`` [m] (means over episodes of the per-episode
        means over vehicles; deviation for CAVs only).
    """
    if not episodes:
        raise ValueError("aggregate() needs at least one episode summary")
    with_cav = any(e["n_cavs"] > 0 for e in episodes)
    pet_key = "pet_cav" if with_cav else "pet_all"
    collided = [e["cav_collision"] if with_cav else e["collisions"]["total"] > 0
                for e in episodes]
    events = sum(e[pet_key]["events"] for e in episodes)
    violations = sum(e[pet_key]["violations"] for e in episodes)
    entered = sum(e["n_vehicles"] for e in episodes)
    exited = sum(round((e["exit_share"] or 0.0) * e["n_vehicles"]) for e in episodes)
    cavs = sum(e["n_cavs"] for e in episodes)
    cav_exited = sum(round((e["cav_exit_share"] or 0.0) * e["n_cavs"]) for e in episodes)
    speed_key = "cav_avg_speed" if with_cav else "hdv_avg_speed"
    return {
        "episodes": len(episodes),
        "collision_rate": float(np.mean(collided)),
        "pet_events": int(events),
        "pet_violations": int(violations),
        "pet_violation_rate": violations / events if events else None,
        "exit_share": exited / entered if entered else None,
        "cav_exit_share": cav_exited / cavs if cavs else None,
        "avg_speed": _mean([e[speed_key] for e in episodes]),
        "mean_deviation": _mean([e["cav_mean_deviation"] for e in episodes]),
    }
