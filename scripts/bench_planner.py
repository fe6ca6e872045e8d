"""Decision latency of a registered planner (``python scripts/bench_speed.py planner ...``).

Runs ``penetration`` episodes with ``--n-cav`` CAVs and ``--n-hdv`` HDVs (``case2`` is 4 + 4)
driven by the planner, and times every decision taken while all the CAVs are on the road
(``--decisions`` of them, over as many seeded episodes as that needs; the first decision,
which compiles or loads the numba kernels, is not counted). Reports median and p95 latency,
iterations per second and the pruned share where the planner records them, pinned to one
core. ``--sweep`` repeats it for 1 .. ``--max-cav`` CAVs. The last line printed is JSON,
keys with their unit. For the MCTS, ``backed_up_share_mean`` is the mean share of the
iterations that reached a backup (an iteration ends without one only when the search's part
of the tree is full; before per-agent pruning, one agent without a safe action stopped it),
and ``slowest_tenth`` / ``fastest_half`` the mean latency, expanded nodes, pruned share and
forced CAVs of its slowest tenth and its fastest half of the decisions.

Examples::

    python scripts/bench_speed.py planner --planner mcts-d8 --n-cav 4 --n-hdv 4
    python scripts/bench_speed.py planner --planner mcts-d8 --sweep --n-hdv 4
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

import planners
from roundabout_env.env import RoundaboutParallelEnv
from roundabout_env.episode import episode_seed


def measure(name: str, n_cav: int, n_hdv: int, decisions: int, seed: int,
            overrides: dict[str, Any]) -> dict[str, Any]:
    """Latency figures of ``decisions`` timed decisions with all ``n_cav`` CAVs live."""
    planner = planners.make(name, **overrides)
    env = RoundaboutParallelEnv("penetration", n_cav=n_cav, n_hdv=n_hdv,
                                hdv_on_ring=min(2, n_hdv))
    times: list[float] = []
    iterations: list[float] = []
    pruned: list[float] = []
    backed: list[float] = []
    load: list[tuple[float, float, float]] = []  # expanded nodes, pruned share, forced CAVs
    warm = False
    episode = 0
    while len(times) < decisions:
        ep_seed = episode_seed(seed, episode)
        episode += 1
        planner.reset(ep_seed)
        obs, _ = env.reset(seed=ep_seed)
        while env.agents and len(times) < decisions:
            t0 = time.perf_counter()
            actions = planner.act(obs, env.snapshot())
            elapsed = time.perf_counter() - t0
            if not warm:
                warm = True
            elif len(env.agents) == n_cav:
                times.append(elapsed)
                stats = planner.last_stats
                if "iterations" in stats:
                    iterations.append(stats["iterations"] / max(elapsed, 1e-12))
                if "pruned_share" in stats:
                    pruned.append(stats["pruned_share"])
                if "backed_up_iterations" in stats:
                    backed.append(stats["backed_up_iterations"] / max(stats["iterations"], 1.0))
                if "expanded" in stats:
                    load.append((stats["expanded"], stats["pruned_share"],
                                 stats["forced_agents"]))
            obs, *_ = env.step(actions)
        if episode > 50 * decisions:
            raise RuntimeError(f"no decision with all {n_cav} CAVs live in {episode} episodes")
    ms = np.asarray(times) * 1e3
    out: dict[str, Any] = {"planner": name, "n_cav": n_cav, "n_hdv": n_hdv,
                           "decisions": len(times), "episodes": episode,
                           "median_ms": round(float(np.median(ms)), 3),
                           "p95_ms": round(float(np.percentile(ms, 95)), 3),
                           "max_ms": round(float(ms.max()), 3)}
    if iterations:
        out["iterations_per_s"] = round(statistics.median(iterations), 1)
    if pruned:
        out["pruned_share_mean"] = round(float(np.mean(pruned)), 4)
    if backed:
        out["backed_up_share_mean"] = round(float(np.mean(backed)), 4)
    if load:
        out.update(_load_by_latency(ms, np.asarray(load)))
    return out


def _load_by_latency(ms: np.ndarray, load: np.ndarray) -> dict[str, dict[str, float]]:
    """The MCTS's search load in its slowest tenth and its fastest half of the decisions.

    Args:
        ms: ``[n]`` decision latencies [ms].
        load: ``[n, 3]`` expanded nodes, pruned share and forced CAVs of each decision.
    """
    out = {}
    for key, sel in (("slowest_tenth", ms >= np.percentile(ms, 90)),
                     ("fastest_half", ms < np.percentile(ms, 50))):
        if sel.any():
            mean = load[sel].mean(axis=0)
            out[key] = {"mean_ms": round(float(ms[sel].mean()), 3),
                        "expanded_mean": round(float(mean[0]), 1),
                        "pruned_share_mean": round(float(mean[1]), 4),
                        "forced_agents_mean": round(float(mean[2]), 2)}
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--planner", default="mcts-d8",
                        help=f"one of {planners.names()}, or NAME+shield for any of them")
    parser.add_argument("--n-cav", type=int, default=4)
    parser.add_argument("--n-hdv", type=int, default=4)
    parser.add_argument("--decisions", type=int, default=100, help="timed decisions per N")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sweep", action="store_true", help="N = 1 .. --max-cav CAVs")
    parser.add_argument("--max-cav", type=int, default=8)
    parser.add_argument("--iterations", type=int, help="override the planner's iterations")
    args = parser.parse_args(argv)
    if not planners.is_known(args.planner):
        parser.error(f"unknown --planner {args.planner!r}; known: {planners.names()}")
    if args.n_cav < 1 or args.n_hdv < 0 or args.decisions < 1 or args.max_cav < 1:
        parser.error("--n-cav, --decisions and --max-cav must be >= 1 and --n-hdv >= 0")
    overrides = {} if args.iterations is None else {"iterations": args.iterations}
    pin_one_core()
    if not args.sweep:
        result = measure(args.planner, args.n_cav, args.n_hdv, args.decisions, args.seed,
                         overrides)
    else:
        rows = []
        for n in range(1, args.max_cav + 1):
            row = measure(args.planner, n, args.n_hdv, args.decisions, args.seed, overrides)
            sys.stderr.write(json.dumps(row) + "\n")
            rows.append(row)
        result = {"planner": args.planner, "n_hdv": args.n_hdv, "sweep": rows}
    sys.stdout.write(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
