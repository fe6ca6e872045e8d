"""One job in a worker: construct the planner by name, run the episode, build its record.

Everything here runs in the worker process (local pool or Ray) and returns plain data, so
the main process is the only writer of the output directory. Any exception of the planner
(its construction included: a missing module, a bad override) becomes an error record
with the traceback instead of stopping the sweep.
"""

from __future__ import annotations

import importlib
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from roundabout_bench.jobs import Job
from roundabout_env.episode import EpisodeResult, run_episode
from roundabout_env.pet import pet_events
from roundabout_env.state import ACTIVE

TIMING_KEY = "timing"
"""Record entry with the wall-clock figures, the only part of a record that varies between
two runs of the same job."""
COUNTED_STATS = ("interventions", "forced_agents", "agents")
"""``last_stats`` entries summed over an episode's decisions into the record's
``decision_counts`` when the planner reports them (the safety shield's, ``planners.shield``)."""


class StatsTally:
    """A planner whose :data:`COUNTED_STATS` of ``last_stats`` are summed over its decisions.

    Args:
        planner: the planner to run (``act``, ``reset``, ``last_stats``).
    """

    def __init__(self, planner: Any) -> None:
        self.planner = planner
        self.totals: dict[str, float] = {}
        """Sum over the decisions of each counted entry the planner reported."""

    def reset(self, seed: int | None = None) -> None:
        """Reset the planner and the sums."""
        self.planner.reset(seed)
        self.totals = {}

    def act(self, observations: dict[str, np.ndarray], snapshot: Any) -> dict[str, Any]:
        """The planner's actions; its counted statistics are added to :attr:`totals`."""
        actions = self.planner.act(observations, snapshot)
        stats = self.planner.last_stats
        for key in COUNTED_STATS:
            if key in stats:
                self.totals[key] = self.totals.get(key, 0.0) + float(stats[key])
        return actions


@dataclass
class Outcome:
    """What a worker returns for one job.

    Attributes:
        key: the job's key.
        record: the JSON-ready episode record (see :func:`episode_record`).
        series: ``None`` for an error record, else the arrays of :func:`episode_series`.
    """

    key: str
    record: dict[str, Any]
    series: dict[str, np.ndarray] | None


def make_planner(spec: str) -> Any:
    """A fresh planner from a registered name or a ``"module:attribute"`` factory path."""
    if ":" in spec:
        module, attribute = spec.split(":", 1)
        return getattr(importlib.import_module(module), attribute)()
    import planners

    return planners.make(spec)


def _job_fields(job: Job) -> dict[str, Any]:
    return {"key": job.key, "planner": job.planner, "experiment": job.experiment,
            "variant": job.variant, "scenario": job.scenario, "episode": job.episode,
            "base_seed": job.base_seed, "seed": job.seed, "overrides": job.overrides}


def _moments(values: np.ndarray) -> dict[str, float | int]:
    return {"n": int(values.size), "sum": float(values.sum()),
            "sum_sq": float(np.square(values).sum())}


def _cav_columns(result: EpisodeResult) -> np.ndarray:
    """CAV slots in ``per_cav`` order (by agent index)."""
    return np.array([c["slot"] for c in result.metrics["per_cav"]], dtype=np.int64)


def episode_series(result: EpisodeResult) -> dict[str, np.ndarray]:
    """The figure data of an episode, compact (float32, CAV columns only).

    Returns:
        ``t [T]`` [s]; ``agent [C]``; ``v``, ``accel``, ``yaw_rate``, ``e`` ``[T, C]`` of the
        CAVs in agent order, ``nan`` where the CAV is not active; ``pet [E]`` [s] and
        ``pet_kind [E]`` (index into ``pet.PET_KINDS``) of the conflict events involving
        a CAV; ``decision_times [D]`` [s] (wall clock).
    """
    from roundabout_env.pet import PET_KINDS

    log = result.log
    cols = _cav_columns(result)
    active = log.status[:, cols] == ACTIVE
    out: dict[str, np.ndarray] = {"t": log.t.astype(np.float32),
                                  "agent": log.agent[cols].astype(np.int16)}
    for name in ("v", "accel", "yaw_rate", "e"):
        out[name] = np.where(active, getattr(log, name)[:, cols], np.nan).astype(np.float32)
    cav = log.is_cav != 0
    events = [e for e in pet_events(log) if cav[e.first] or cav[e.second]]
    out["pet"] = np.array([e.pet for e in events], dtype=np.float32)
    out["pet_kind"] = np.array([PET_KINDS.index(e.kind) for e in events], dtype=np.int8)
    out["decision_times"] = np.asarray(result.decision_times, dtype=np.float32)
    return out


def episode_record(job: Job, result: EpisodeResult,
                   decision_counts: dict[str, float] | None = None) -> dict[str, Any]:
    """The JSON-ready record of a finished episode.

    Keys: the job's fields (``key``, ``planner``, ``experiment``, ``variant``, ``scenario``,
    ``episode``, ``base_seed``, ``seed``, ``overrides``); ``metrics`` (every figure of
    :func:`roundabout_env.metrics.summarize`, ``per_cav`` included); ``cav_speed`` and
    ``cav_deviation`` (``n``, ``sum``, ``sum_sq`` of the speed [m/s] and of ``|e|`` [m]
    over the active CAV records, for pooled means and standard deviations); ``steps``;
    ``decisions``; ``decision_counts`` (:class:`StatsTally`'s sums, ``{}`` for a planner
    that reports none of :data:`COUNTED_STATS`); ``error`` (``None``); and ``timing``:
    ``wall_time_s`` and the decision latency ``median_ms``, ``p95_ms``, ``max_ms`` (wall
    clock, so not reproducible).
    """
    log = result.log
    cols = _cav_columns(result)
    active = log.status[:, cols] == ACTIVE
    times_ms = np.asarray(result.decision_times) * 1e3
    timing = {"wall_time_s": result.wall_time}
    if times_ms.size:
        timing.update(decision_median_ms=float(np.median(times_ms)),
                      decision_p95_ms=float(np.percentile(times_ms, 95)),
                      decision_max_ms=float(times_ms.max()))
    return {**_job_fields(job), "metrics": result.metrics,
            "cav_speed": _moments(log.v[:, cols][active]),
            "cav_deviation": _moments(np.abs(log.e[:, cols][active])),
            "steps": result.steps, "decisions": len(result.decision_times),
            "decision_counts": dict(decision_counts or {}), "error": None,
            TIMING_KEY: timing}


def error_record(job: Job, exc: BaseException, wall_time: float) -> dict[str, Any]:
    """The record of a job that raised: type, message and traceback."""
    return {**_job_fields(job), "metrics": None, "error": {
        "type": type(exc).__name__, "message": str(exc),
        "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))},
        TIMING_KEY: {"wall_time_s": wall_time}}


def execute(job: Job) -> Outcome:
    """Run one job with a freshly constructed planner (no state shared between episodes).

    Returns:
        The record and series, or an error record when anything raised.
    """
    start = time.perf_counter()
    try:
        tally = StatsTally(make_planner(job.planner))
        result = run_episode(job.scenario, tally, job.seed, **job.overrides)
        return Outcome(job.key, episode_record(job, result, tally.totals),
                       episode_series(result))
    except Exception as exc:
        return Outcome(job.key, error_record(job, exc, time.perf_counter() - start), None)


def render_gif(item: tuple[Job, str]) -> str:
    """Run ``job`` again with rendering and write its GIF to ``path``; returns the path."""
    job, path = item
    from roundabout_env.render import save_gif

    frames: list[np.ndarray] = []
    run_episode(job.scenario, make_planner(job.planner), job.seed, frames=frames,
                **job.overrides)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_gif(frames, path)
    return path
