"""Train multi-agent PPO with one shared policy on RLlib (the ``rllib`` extra).

Example (the run in the README)::

    python scripts/train_rllib.py --timesteps 300000 --seed 0 --out runs/rllib_seed0

Ray runs locally on this machine's cores unless ``--address`` names a cluster (``auto``, or
``ray://HEAD:10001``); ``--num-env-runners`` sampling actors each step
``--envs-per-runner`` worlds, the learner updates in this process. Writes under ``--out``:
``config.json``, ``progress.jsonl`` (one line per iteration, appended as it goes), the
algorithm checkpoint ``checkpoint/`` (every ``--checkpoint-every`` iterations and at the
end), ``summary.json`` (steps, wall time, agent steps per second) and, with
``--eval-episodes`` > 0, ``evaluation.json``: the trained policy as the ``rllib`` planner on
held-out seeded Case 1 and Case 2 episodes (the seeds of ``scripts/train_rl.py``'s
evaluations). The trained policy then runs as a planner:
``python scripts/simulate.py --planner rllib --model RUN_DIR``. The last line on stdout is a
JSON summary. The run is reproducible for ``--seed`` (the script restarts itself with a fixed
``PYTHONHASHSEED``; see :mod:`baselines.rllib_train`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from train_rl import key_values

from baselines.rl_train import DEFAULT_PENALTY, EVAL_SEED_OFFSET, run_policy
from baselines.rllib_policy import RllibPolicy
from baselines.rllib_train import RllibConfig, fix_hash_seed, train


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    defaults = RllibConfig()
    parser.add_argument("--timesteps", type=int, default=defaults.timesteps,
                        help="env steps to train for (all CAVs of a world step together)")
    parser.add_argument("--scenarios", default=",".join(defaults.scenarios),
                        help="training scenarios, used in turn (comma-separated)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--address", help="Ray cluster to join (default: a local instance)")
    parser.add_argument("--num-env-runners", type=int, default=defaults.num_env_runners)
    parser.add_argument("--envs-per-runner", type=int, default=defaults.envs_per_runner)
    parser.add_argument("--train-batch", type=int, default=defaults.train_batch,
                        help="env steps per PPO iteration")
    parser.add_argument("--minibatch", type=int, default=defaults.minibatch)
    parser.add_argument("--epochs", type=int, default=defaults.epochs)
    parser.add_argument("--lr", type=float, default=defaults.lr)
    parser.add_argument("--hidden", default=",".join(map(str, defaults.hidden)),
                        help="hidden layer widths of actor and critic, e.g. 256,256")
    parser.add_argument("--penalty", type=float, default=DEFAULT_PENALTY,
                        help="collision / off-road penalty of the interim reward")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override for every world (repeatable)")
    parser.add_argument("--checkpoint-every", type=int, default=defaults.checkpoint_every,
                        help="iterations between checkpoints")
    parser.add_argument("--eval-episodes", type=int, default=20,
                        help="held-out episodes per scenario after training (0: none)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    if args.eval_episodes < 0:
        parser.error(f"--eval-episodes must be >= 0, got {args.eval_episodes}")
    try:
        hidden = tuple(int(w) for w in args.hidden.split(","))
    except ValueError:
        parser.error(f"bad --hidden {args.hidden!r}; expected widths like 256,256")
    try:
        config = RllibConfig(
            scenarios=tuple(s.strip() for s in args.scenarios.split(",")), seed=args.seed,
            timesteps=args.timesteps, num_env_runners=args.num_env_runners,
            envs_per_runner=args.envs_per_runner, train_batch=args.train_batch,
            minibatch=args.minibatch, epochs=args.epochs, lr=args.lr, hidden=hidden,
            penalty=args.penalty, overrides=key_values(parser, args.set, "--set"),
            checkpoint_every=args.checkpoint_every)
    except ValueError as err:
        parser.error(str(err))
    summary = train(config, args.out, address=args.address, progress=not args.no_progress)
    if args.eval_episodes:
        evaluation = run_policy(RllibPolicy(args.out), ("case1", "case2"),
                                args.seed + EVAL_SEED_OFFSET, args.eval_episodes)
        (args.out / "evaluation.json").write_text(json.dumps(evaluation, indent=2) + "\n")
        summary["evaluation"] = {
            scenario: {k: figures[k] for k in ("collision_rate", "pet_violation_rate",
                                               "avg_speed", "cav_exit_share") if k in figures}
            for scenario, figures in evaluation.items()}
    sys.stdout.write(json.dumps(summary) + "\n")


if __name__ == "__main__":
    fix_hash_seed()  # restarts with PYTHONHASHSEED fixed: RLlib's runs depend on it
    main()
