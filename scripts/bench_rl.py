"""RL throughput: the raw VecEnv and PPO training on it (``python scripts/bench_speed.py rl``).

Raw VecEnv: :class:`baselines.vec_env.RoundaboutVecEnv` over the training mix (``--worlds``
worlds, half ``case1``, half ``case2``) stepped with uniformly random discrete actions
(pre-drawn), auto-resets included, for both reward models and both world paths (``core``:
:class:`baselines.core_world.CoreWorld`, the default; ``pettingzoo``: each world's
PettingZoo env). Reported per second of wall time: *slot steps* (SB3 timesteps: one per CAV
slot and step, idle slots of exited CAVs included) and *agent steps* (actions that reached a
live CAV). PPO: ``MaskablePPO`` with the training defaults of ``baselines.rl_train`` for
``--ppo-steps`` timesteps (rollouts and updates; the figure a training run sees). The process
is pinned to one core and torch to one thread; figures are medians over ``--repeats`` runs.
The last line on stdout is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

import numpy as np
from bench_common import pin_one_core


def _vec_rates(worlds: int, steps: int, repeats: int, seed: int, reward_model: str,
               core: bool) -> dict[str, Any]:
    from baselines.vec_env import RoundaboutVecEnv

    venv = RoundaboutVecEnv(["case1", "case2"] * (worlds // 2), seed=seed, core=core,
                            overrides={"reward_model": reward_model})
    venv.reset()
    rng = np.random.default_rng(seed)
    for _ in range(10):  # compile / cache load
        venv.step(rng.integers(0, 15, venv.num_envs))
    slot_rates, agent_rates = [], []
    for _ in range(repeats):
        draws = rng.integers(0, 15, size=(steps, venv.num_envs))
        agents0 = venv.agent_steps
        start = time.perf_counter()
        for k in range(steps):
            venv.step(draws[k])
        wall = time.perf_counter() - start
        slot_rates.append(steps * venv.num_envs / wall)
        agent_rates.append((venv.agent_steps - agents0) / wall)
    return {"slot_steps_per_s": round(statistics.median(slot_rates), 1),
            "agent_steps_per_s": round(statistics.median(agent_rates), 1),
            "agent_steps_per_s_runs": [round(r, 1) for r in agent_rates]}


def ppo_rate(ppo_steps: int, repeats: int, seed: int) -> dict[str, Any]:
    from baselines.rl_train import TrainConfig, make_model, make_vec_env

    config = TrainConfig(seed=seed, total_steps=ppo_steps)
    venv = make_vec_env(config)
    model = make_model(config, venv, None)
    model.learn(2048)  # compile, first rollout
    slot_rates, agent_rates = [], []
    for _ in range(repeats):
        steps0, agents0 = model.num_timesteps, venv.agent_steps
        start = time.perf_counter()
        model.learn(ppo_steps, reset_num_timesteps=False)
        wall = time.perf_counter() - start
        slot_rates.append((model.num_timesteps - steps0) / wall)
        agent_rates.append((venv.agent_steps - agents0) / wall)
    return {"ppo_slot_steps_per_s": round(statistics.median(slot_rates), 1),
            "ppo_slot_steps_per_s_runs": [round(r, 1) for r in slot_rates],
            "ppo_agent_steps_per_s": round(statistics.median(agent_rates), 1),
            "ppo_slots": venv.num_envs, "ppo_rollout_slot_steps": model.n_steps * venv.num_envs}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", type=int, default=16, help="worlds in the raw VecEnv")
    parser.add_argument("--steps", type=int, default=1500, help="VecEnv steps per run")
    parser.add_argument("--ppo-steps", type=int, default=65_536, help="PPO timesteps per run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.worlds < 2 or args.worlds % 2:
        parser.error(f"--worlds must be even and >= 2, got {args.worlds}")
    pin_one_core()
    import torch

    torch.set_num_threads(1)
    out: dict[str, Any] = {"worlds": args.worlds, "slots": 4 * args.worlds,
                           "actions": "uniform random discrete"}
    for reward_model in ("interim", "paper"):
        for core in (True, False):
            path = "core" if core else "pettingzoo"
            rates = _vec_rates(args.worlds, args.steps, args.repeats, args.seed, reward_model,
                               core)
            out.update({f"vecenv_{path}_{reward_model}_{k}": v for k, v in rates.items()})
    out.update(ppo_rate(args.ppo_steps, args.repeats, args.seed))
    out["ppo_reward_model"] = "interim"
    out["target_vecenv_agent_steps_per_s"] = 50_000
    sys.stdout.write(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
