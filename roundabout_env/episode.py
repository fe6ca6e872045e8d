"""Run one episode through the core and return its record."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from roundabout_env.dynamics import Controls, step
from roundabout_env.env import RoundaboutParallelEnv, Snapshot
from roundabout_env.metrics import summarize
from roundabout_env.records import EpisodeLog, Recorder
from roundabout_env.scenarios import initial_state, make_params, n_agents
from roundabout_env.state import ACTIVE, I_STATUS, WAITING
from roundabout_env.streams import WORLD, generator, planner_seed

Policy = Callable[[dict[str, np.ndarray], Snapshot], dict[str, Any]]


@dataclass
class EpisodeResult:
    """Record of one episode.

    Attributes:
        scenario: preset name.
        seed: episode seed.
        log: per-step trajectories of every vehicle.
        metrics: :func:`roundabout_env.metrics.summarize` of the log.
        steps: number of steps simulated.
        wall_time: wall-clock time of the whole episode [s].
        decision_times: wall-clock time of each policy call [s].
    """

    scenario: str
    seed: int
    log: EpisodeLog
    metrics: dict[str, Any]
    steps: int
    wall_time: float
    decision_times: list[float] = field(default_factory=list)


def episode_seed(seed: int, index: int) -> int:
    """Seed of episode ``index`` of a run seeded ``seed`` (the same for every planner)."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def run_episode(scenario: str = "case2", policy: Any = None, seed: int = 0, *,
                action_type: str = "discrete", frames: list[np.ndarray] | None = None,
                **overrides: Any) -> EpisodeResult:
    """Run one episode to its end (every vehicle gone, or the time limit).

    Args:
        scenario: preset name.
        policy: an object with ``act(observations, snapshot) -> actions`` (and optionally
            ``reset(seed)``), or such a callable; required when the scenario has CAVs.
        seed: the episode seed: the world, the sensors and the policy draw from independent
            streams spawned from it (:mod:`roundabout_env.streams`); the policy's ``reset``
            gets :func:`~roundabout_env.streams.planner_seed` of it.
        action_type: ``"discrete"`` or ``"continuous"``.
        frames: if a list is given, an RGB frame of every step is appended to it (needs the
            ``render`` extra).
        **overrides: flat config overrides.

    Returns:
        The :class:`EpisodeResult`.

    Raises:
        ValueError: bad scenario, override or action type, or no ``policy`` for a scenario
            with CAVs.
    """
    params = make_params(scenario, **overrides)
    start = time.perf_counter()
    recorder = Recorder(params)
    renderer = None
    if frames is not None:
        from roundabout_env.render import Renderer

        renderer = Renderer(params, render_mode="rgb_array")
    decision_times: list[float] = []
    if n_agents(params) == 0:
        rng = generator(seed, WORLD)
        world = initial_state(params, rng)
        idle = Controls.idle(world.n)
        limit = params.scenario.time_limit - 1e-9
        while True:
            recorder.add(world)
            if renderer is not None:
                frames.append(renderer.draw(world))
            status = world.i[I_STATUS]
            if world.t >= limit or not np.any((status == ACTIVE) | (status == WAITING)):
                break
            world = step(world, idle, params, rng)
    else:
        if policy is None:
            raise ValueError(f"scenario {scenario!r} has CAVs: run_episode needs a policy")
        act = policy.act if hasattr(policy, "act") else policy
        if hasattr(policy, "reset"):
            policy.reset(planner_seed(seed))
        env = RoundaboutParallelEnv.from_params(params, action_type=action_type)
        obs, _ = env.reset(seed=seed)
        while True:
            world = env.world
            recorder.add(world)
            if renderer is not None:
                frames.append(renderer.draw(world))
            if not env.agents:
                break
            t0 = time.perf_counter()
            actions = act(obs, env.snapshot())
            decision_times.append(time.perf_counter() - t0)
            obs, *_ = env.step(actions)
    if renderer is not None:
        renderer.close()
    log = recorder.log()
    metrics = summarize(log, free_speed=params.dynamics.v_des)
    return EpisodeResult(scenario, seed, log, metrics, log.n_steps - 1,
                         time.perf_counter() - start, decision_times)
