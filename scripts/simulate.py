"""Run episodes of a scenario with one planner (default: the rule-based ``idm``) and summarise.

Example::

    python scripts/simulate.py --scenario case2 --episodes 20 --seed 0 --gif case2.gif \
        --summary case2_summary.json

CAVs are driven by ``--planner`` (any name of ``planners.names()``, or one behind the safety
shield such as ``ppo+shield``; default ``idm``, the noise-free human-driver model); a learned
planner loads the policy saved at ``--model`` instead of the shipped one (``rllib``, which
ships none, needs it: ``--planner rllib --model RUN_DIR`` of ``scripts/train_rllib.py``). Episode
``i`` uses the seed ``episode_seed(seed, i)``. A progress bar goes to stderr; with ``--out``
every episode's metrics are appended to a JSONL file as soon as it ends; the last line on
stdout is the JSON summary of the run (also written to ``--summary``), with Wilson 95%
intervals of the collision share and of the PET violation share, as the benchmark gives them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

import planners
from roundabout_bench.stats import wilson
from roundabout_env.aggregate import aggregate
from roundabout_env.episode import episode_seed, run_episode
from roundabout_env.scenarios import PRESETS


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="case2", choices=sorted(PRESETS))
    parser.add_argument("--planner", default="idm",
                        help=f"one of {planners.names()}, or NAME+shield for any of them")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", type=Path,
                        help="saved policy for a learned planner (path=...: ppo, distilled, "
                             "sac, rllib)")
    parser.add_argument("--action-type", default="discrete", choices=["discrete", "continuous"])
    parser.add_argument("--gif", type=Path, help="write a GIF of the first episode here")
    parser.add_argument("--out", type=Path, help="append per-episode metrics (JSONL) here")
    parser.add_argument("--summary", type=Path, help="also write the run summary (JSON) here")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    summaries = []
    if not planners.is_known(args.planner):
        parser.error(f"unknown --planner {args.planner!r}; known: {planners.names()}")
    try:
        planner = planners.make(args.planner,
                                **({} if args.model is None else {"path": args.model}))
    except TypeError as err:
        if "path" not in str(err):
            raise
        parser.error(f"--planner {args.planner} takes no --model ({err})")
    except ValueError as err:
        parser.error(str(err))
    for i in tqdm(range(args.episodes), desc=f"{args.planner} {args.scenario}", unit="ep",
                  file=sys.stderr):
        frames = [] if (args.gif is not None and i == 0) else None
        result = run_episode(args.scenario, planner, episode_seed(args.seed, i),
                             action_type=args.action_type, frames=frames)
        summaries.append(result.metrics)
        if args.out is not None:
            with args.out.open("a") as fh:
                fh.write(json.dumps({"episode": i, "seed": result.seed, **result.metrics}) + "\n")
        if frames:
            from roundabout_env.render import save_gif

            save_gif(frames, args.gif)
    figures = aggregate(summaries)
    summary = {"planner": args.planner, "scenario": args.scenario, "seed": args.seed,
               **figures,
               "collision_rate_ci95": wilson(round(figures["collision_rate"] * args.episodes),
                                             args.episodes),
               "pet_violation_rate_ci95": wilson(figures["pet_violations"],
                                                 figures["pet_events"])}
    if args.gif is not None:
        summary["gif"] = str(args.gif)
    if args.summary is not None:
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    sys.stdout.write(json.dumps(summary) + "\n")


if __name__ == "__main__":
    main()
