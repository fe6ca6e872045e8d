"""RLlib PPO training throughput beside SB3's (``python scripts/bench_speed.py rllib``).

RLlib: :func:`baselines.rllib_train.ppo_config` at its defaults (the SB3 baseline's
hyperparameters: 16 worlds, about 10,000 agent steps per update, 5 epochs, 128x128 layers)
on a local Ray instance, once with ``--runners`` sampling actors (one core each, the learner
in this process) and once with none (sampling and learning in this process). Each is timed
over ``--iterations`` training iterations after one warm-up iteration (actor start-up, numba
cache load); reported per second of wall time: agent steps (actions of live CAVs), with the
per-iteration sampling and update times RLlib measures. SB3: ``MaskablePPO`` with the
training defaults of :mod:`baselines.rl_train` on one core and one torch thread, as
``bench_speed.py rl`` measures it (run last, after Ray has shut down, pinned to one core).
Figures are medians over iterations (RLlib) and runs (SB3). The last line on stdout is a
JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

from bench_common import pin_one_core
from bench_rl import ppo_rate


def _rllib_rate(runners: int, iterations: int, seed: int) -> dict[str, Any]:
    from baselines.rllib_train import RllibConfig, agent_steps, ppo_config

    algo = ppo_config(RllibConfig(seed=seed, num_env_runners=runners)).build_algo()
    try:
        rates, sampling, update = [], [], []
        last = None
        for k in range(iterations + 1):
            start = time.perf_counter()
            result = algo.train()
            wall = time.perf_counter() - start
            steps = agent_steps(result)
            if k > 0:  # the first iteration warms up
                rates.append((steps - last) / wall)
                sampling.append(result["timers"]["env_runner_sampling_timer"])
                update.append(result["timers"]["learner_update_timer"])
            last = steps
    finally:
        algo.stop()
    return {"agent_steps_per_s": round(statistics.median(rates), 1),
            "agent_steps_per_s_runs": [round(r, 1) for r in rates],
            "sampling_s_per_iteration": round(statistics.median(sampling), 2),
            "update_s_per_iteration": round(statistics.median(update), 2)}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runners", type=int, default=2, help="RLlib env runners")
    parser.add_argument("--iterations", type=int, default=5, help="timed RLlib iterations")
    parser.add_argument("--ppo-steps", type=int, default=65_536,
                        help="SB3 PPO timesteps per run")
    parser.add_argument("--repeats", type=int, default=3, help="SB3 runs")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.runners < 1 or args.iterations < 1 or args.repeats < 1:
        parser.error("--runners, --iterations and --repeats must be >= 1")
    import ray

    ray.init(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        out: dict[str, Any] = {"ray": ray.__version__, "cpus": ray.cluster_resources()["CPU"]}
        for runners in (args.runners, 0):
            rates = _rllib_rate(runners, args.iterations, args.seed)
            out.update({f"rllib_{runners}_runners_{k}": v for k, v in rates.items()})
    finally:
        ray.shutdown()
    pin_one_core()
    import torch

    torch.set_num_threads(1)
    sb3 = ppo_rate(args.ppo_steps, args.repeats, args.seed)
    out["sb3_ppo_one_core_agent_steps_per_s"] = sb3["ppo_agent_steps_per_s"]
    out["sb3_ppo_one_core_slot_steps_per_s_runs"] = sb3["ppo_slot_steps_per_s_runs"]
    sys.stdout.write(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
