"""Speed benchmarks (not timed tests); each prints one JSON line last.

``python scripts/bench_speed.py env``: PettingZoo env steps per second on ``case2`` with
random discrete actions (observations, rewards and infos included; resets counted in; the
numba compile or cache-load time is measured apart), the world state copy time, and, when
``highway-env`` is installed (``pip install -e ".[bench]"``), highway-env's ``roundabout-v0``
with random actions side by side, compared as simulated seconds per wall-clock second. The
process is pinned to one core. Figures are medians over ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import timeit
from typing import Any

import numpy as np


def _pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def _ours(steps: int, repeats: int, seed: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    import roundabout_env

    env = roundabout_env.parallel_env("case2")
    env.reset(seed=seed)
    env.step(dict.fromkeys(env.agents, 7))
    compile_s = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    rates, agents_per_step, resets = [], [], 0
    for _ in range(repeats):
        env.reset(seed=int(rng.integers(1 << 31)))
        draws = rng.integers(0, 15, size=(steps, len(env.possible_agents)))
        live = 0
        start = time.perf_counter()
        for k in range(steps):
            if not env.agents:
                env.reset()
                resets += 1
            live += len(env.agents)
            env.step({a: int(draws[k, i]) for i, a in enumerate(env.agents)})
        rates.append(steps / (time.perf_counter() - start))
        agents_per_step.append(live / steps)
    world = env.world
    copy_us = [t / 10000 * 1e6 for t in timeit.repeat(world.copy, number=10000, repeat=7)]
    rate = statistics.median(rates)
    return {
        "compile_or_cache_load_s": round(compile_s, 3),
        "env_steps_per_s": round(rate, 1),
        "env_steps_per_s_runs": [round(r, 1) for r in rates],
        "mean_live_agents_per_step": round(float(np.mean(agents_per_step)), 2),
        "resets": resets,
        "state_copy_us": round(statistics.median(copy_us), 3),
        "sim_s_per_wall_s": round(rate * env.params.dynamics.dt, 1),
    }


def _highway(steps: int, repeats: int, seed: int) -> dict[str, Any] | None:
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401
    except ImportError:
        return None
    env = gym.make("roundabout-v0")
    env.reset(seed=seed)
    cfg = env.unwrapped.config
    sim_per_step = 1.0 / cfg["policy_frequency"]
    rng = np.random.default_rng(seed)
    rates = []
    for _ in range(repeats):
        env.reset(seed=int(rng.integers(1 << 31)))
        draws = rng.integers(0, env.action_space.n, size=steps)
        start = time.perf_counter()
        for k in range(steps):
            _, _, term, trunc, _ = env.step(int(draws[k]))
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - start))
    rate = statistics.median(rates)
    return {
        "highway_env_steps_per_s": round(rate, 2),
        "highway_env_sim_s_per_step": sim_per_step,
        "highway_env_simulation_frequency_hz": cfg["simulation_frequency"],
        "highway_env_sim_s_per_wall_s": round(rate * sim_per_step, 2),
    }


def bench_env(args: argparse.Namespace) -> dict[str, Any]:
    """Env throughput, state copy time and the highway-env comparison."""
    out = _ours(args.steps, args.repeats, args.seed)
    hw = _highway(args.highway_steps, args.repeats, args.seed)
    if hw is None:
        out["highway_env"] = "not installed (pip install -e '.[bench]')"
    else:
        out.update(hw)
        out["ratio_sim_s_per_wall_s"] = round(
            out["sim_s_per_wall_s"] / hw["highway_env_sim_s_per_wall_s"], 1)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    env = sub.add_parser("env", help="env steps per second, state copy, highway-env")
    env.add_argument("--steps", type=int, default=5000, help="steps per run")
    env.add_argument("--highway-steps", type=int, default=100, help="highway-env steps per run")
    env.add_argument("--repeats", type=int, default=5, help="runs; medians are reported")
    env.add_argument("--seed", type=int, default=0)
    env.set_defaults(func=bench_env)
    args = parser.parse_args(argv)
    _pin_one_core()
    result = args.func(args)
    sys.stdout.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
