"""Speed benchmarks (not timed tests); each prints one JSON line last.

``python scripts/bench_speed.py env``: PettingZoo env steps per second on ``case2`` with
random discrete actions, with the default paper reward (which runs ``safety.assess`` every
step) and with ``reward_model="interim"`` (observations, rewards and infos included; resets
counted in; the
numba compile or cache-load time is measured apart), the world state copy time, and, when
``highway-env`` is installed (``pip install -e ".[bench]"``), highway-env's ``roundabout-v0``
with random actions side by side, compared as simulated seconds per wall-clock second. The
process is pinned to one core. Figures are medians over ``--repeats`` runs.

``python scripts/bench_speed.py safety``: one full ``safety.assess`` (every C2C and C2H pair,
horizon 8) on Case 2 states with all 4 CAVs and 4 HDVs on the road, sampled along episodes
driven by the IDM reference decisions, with its parts: the nominal prediction (8
``step_kernel`` calls) and, inside each step, the route pieces and conflict distances
(``route_paths``) and the driver decisions (``route_paths`` plus the driver model of every vehicle);
the driver decisions also on as many dense states (``demand`` at 720 veh/h per arm, about 25
vehicles on the road); the 8 C2B distances; the HDV uncertainty growth ratios outer / inner
lane at 12 s; and
the exact Shapley credit for 8 CAVs (``scripts/bench_credit.py``).

``python scripts/bench_speed.py planner --planner NAME ...``: decision latency of any
registered planner (``scripts/bench_planner.py``). ``python scripts/bench_speed.py rl ...``:
RL training and VecEnv throughput (``scripts/bench_rl.py``); ``python scripts/bench_speed.py
rllib``: RLlib PPO training throughput beside SB3's (``scripts/bench_rllib.py``, the ``rllib``
extra).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import timeit
from typing import Any

import numpy as np
from bench_common import pin_one_core


def _ours(steps: int, repeats: int, seed: int, reward_model: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    import roundabout_env

    env = roundabout_env.parallel_env("case2", reward_model=reward_model)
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
    out = _ours(args.steps, args.repeats, args.seed, "paper")
    interim = _ours(args.steps, args.repeats, args.seed, "interim")
    out["reward_model"] = "paper"
    out.update({f"interim_reward_{k}": v for k, v in interim.items()
                if k in ("env_steps_per_s", "env_steps_per_s_runs", "sim_s_per_wall_s")})
    hw = _highway(args.highway_steps, args.repeats, args.seed)
    if hw is None:
        out["highway_env"] = "not installed (pip install -e '.[bench]')"
    else:
        out.update(hw)
        out["ratio_sim_s_per_wall_s"] = round(
            out["sim_s_per_wall_s"] / hw["highway_env_sim_s_per_wall_s"], 1)
        out["interim_reward_ratio_sim_s_per_wall_s"] = round(
            out["interim_reward_sim_s_per_wall_s"] / hw["highway_env_sim_s_per_wall_s"], 1)
    return out


def _case2_states(n_states: int, seed: int) -> tuple[Any, list[Any]]:
    """Case 2 states with all eight vehicles active, every fifth step of IDM-driven runs."""
    from roundabout_env.dynamics import Controls, driver_decisions, step
    from roundabout_env.scenarios import initial_state, make_params
    from roundabout_env.state import ACTIVE, I_STATUS

    params = make_params("case2")
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < n_states:
        world = initial_state(params, rng)
        controls = Controls.idle(world.n)
        for k in range(200):
            if not np.all(world.i[I_STATUS] == ACTIVE):
                break
            if k % 5 == 0:
                states.append(world)
            controls.accel[:] = driver_decisions(world, params)[0]
            world = step(world, controls, params, rng)
    return params, states[:n_states]


def _dense_states(n_states: int, seed: int) -> tuple[Any, list[Any]]:
    """States of the ``demand`` preset at 720 veh/h per arm (near capacity).

    Every fifth step from 60 s on of one IDM-driven run: about 25 vehicles on the road.
    """
    from roundabout_env.dynamics import Controls, driver_decisions, step
    from roundabout_env.scenarios import initial_state, make_params

    params = make_params("demand", flow=720)
    rng = np.random.default_rng(seed)
    world = initial_state(params, rng)
    controls = Controls.idle(world.n)
    states = []
    k = 0
    while len(states) < n_states:
        if k >= 300 and k % 5 == 0:
            states.append(world)
        controls.accel[:] = driver_decisions(world, params)[0]
        world = step(world, controls, params, rng)
        k += 1
    return params, states


def _per_call_us(fn: Any, states: list[Any], number: int) -> list[float]:
    out = []
    for st in states:
        out.append(timeit.timeit(lambda st=st: fn(st), number=number) / number * 1e6)
    return out


def bench_safety(args: argparse.Namespace) -> dict[str, Any]:
    """Timings of ``safety.assess`` and its parts on Case 2 states."""
    t0 = time.perf_counter()
    from roundabout_env.dynamics import driver_decisions_kernel, route_paths
    from roundabout_env.safety import assess, c2b_distance, hdv_covariance
    from roundabout_env.safety.params import nominal_kernel
    from roundabout_env.safety.prediction import predict_kernel
    from roundabout_env.state import ACTIVE, F_PSI, F_X, F_Y, I_STATUS

    params, states = _case2_states(args.states, args.seed)
    geo = params.geometry.kernel_arrays
    seg, merge, diverge, conflicts, _, _, ring = geo
    kp = nominal_kernel(params)
    horizon = params.safety.horizon
    parts = {
        "assess": lambda st: assess(st, params),
        "prediction": lambda st: predict_kernel(st.f, st.i, st.t, *geo, kp, horizon),
        "step_paths": lambda st: route_paths(st.f, st.i, seg, merge, diverge, conflicts, ring),
        "driver_decisions": lambda st: driver_decisions_kernel(st.f, st.i, *geo, kp),
        "c2b_8_vehicles": lambda st: c2b_distance(st.f[F_X], st.f[F_Y], st.f[F_PSI], params),
    }
    for fn in parts.values():
        fn(states[0])
    compile_s = time.perf_counter() - t0
    out: dict[str, Any] = {"compile_or_cache_load_s": round(compile_s, 3),
                           "states": len(states), "pairs_per_state": len(assess(states[0],
                                                                                params).i)}
    for name, fn in parts.items():
        runs = [t for _ in range(args.repeats) for t in _per_call_us(fn, states, args.number)]
        out[f"{name}_median_us"] = round(statistics.median(runs), 2)
        if name == "assess":
            out["assess_p95_us"] = round(float(np.percentile(runs, 95)), 2)
            out["assess_max_us"] = round(max(runs), 2)
    dense_params, dense = _dense_states(args.states, args.seed)
    dense_geo = dense_params.geometry.kernel_arrays
    dense_kp = dense_params.kernel

    def dense_fn(st: Any) -> Any:
        return driver_decisions_kernel(st.f, st.i, *dense_geo, dense_kp)

    dense_fn(dense[0])
    runs = [t for _ in range(args.repeats) for t in _per_call_us(dense_fn, dense, args.number)]
    out["dense_vehicles_per_state"] = round(statistics.mean(
        int(np.sum(st.i[I_STATUS] == ACTIVE)) for st in dense), 1)
    out["dense_driver_decisions_median_us"] = round(statistics.median(runs), 2)
    out["prediction_per_step_us"] = round(out["prediction_median_us"] / horizon, 2)
    out["assess_other_median_us"] = round(out["assess_median_us"] - out["prediction_median_us"],
                                          2)
    for name, d in (("radial", 0), ("angular", 1)):
        ratios = [math.sqrt(hdv_covariance(12.0, 1, th, params)[d, d]
                            / hdv_covariance(12.0, 0, th, params)[d, d])
                  for th in (0.0, math.pi / 4)]
        out[f"uncertainty_ratio_{name}_12s"] = round(statistics.mean(ratios), 3)
    out["target_assess_median_us"] = 50.0
    from bench_credit import shapley_benchmark  # scripts/ is on the path of a script

    out.update(shapley_benchmark(n_cavs=8))
    out["target_shapley8_median_us"] = 200.0
    return out


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["planner"]:  # planner latency: scripts/bench_planner.py
        from bench_planner import main as planner_main

        planner_main(argv[1:])
        return
    if argv[:1] == ["rllib"]:  # RLlib training throughput: scripts/bench_rllib.py
        from bench_rllib import main as rllib_main

        rllib_main(argv[1:])
        return
    if argv[:1] == ["rl"]:  # RL training throughput: scripts/bench_rl.py
        from bench_rl import main as rl_main

        rl_main(argv[1:])
        return
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    env = sub.add_parser("env", help="env steps per second, state copy, highway-env")
    env.add_argument("--steps", type=int, default=5000, help="steps per run")
    env.add_argument("--highway-steps", type=int, default=100, help="highway-env steps per run")
    env.add_argument("--repeats", type=int, default=5, help="runs; medians are reported")
    env.add_argument("--seed", type=int, default=0)
    env.set_defaults(func=bench_env)
    safety = sub.add_parser("safety", help="safety.assess on Case 2 states, with its parts")
    safety.add_argument("--states", type=int, default=40,
                        help="Case 2 states timed, and as many dense ones")
    safety.add_argument("--number", type=int, default=200, help="calls per state and run")
    safety.add_argument("--repeats", type=int, default=3, help="runs over all states")
    safety.add_argument("--seed", type=int, default=0)
    safety.set_defaults(func=bench_safety)
    args = parser.parse_args(argv)
    pin_one_core()
    result = args.func(args)
    sys.stdout.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
