"""Replay episodes of a run and print how their traffic moves, to find where they jam.

Example (the near-capacity jam of ``mcts-d8-hv``, README "A value for the speed after the
horizon")::

    python scripts/trace_episode.py --planner mcts-d8-hv --scenario demand --seed 0 \
        --episode 12 --until 130 --override flow=720 --option standoff_s=3

Episode ``--episode`` of a run seeded ``--seed`` is the one the benchmark and
``scripts/simulate.py`` run at that index: the env reset with ``episode_seed(seed, episode)``
and the planner with ``planner_seed`` of it. ``--episode`` may be repeated: the episodes are
replayed in turn, each with its own lines, and the tables below are over all of them.
``--override KEY=VALUE`` sets a scenario or model field as the benchmark's ``--override``
does; ``--option KEY=VALUE`` a field of the planner
(``planners.make(name, KEY=VALUE)``). Every ``--every`` seconds of simulated time it prints one
line: the time [s], the vehicles on the road, how many of them stand (below 0.1 m/s), and
how many have exited and collided so far.

With ``--stages`` it then prints where the CAVs spent their time, one line per stage of the
route (entry line, entry arc, ring, exit arc, exit line): the time per CAV that entered [s],
the share of it standing, their mean speed there [m/s], and, for a planner that reports
whether each agent's action passed its safety validation (the MCTS's ``last_safe``), the
share of the CAV decisions there with no safe action. Compare two planners on the same
episode (README "Near capacity on the fixed world: where the MCTS's CAVs lose time")::

    python scripts/trace_episode.py --planner mcts-d8 --scenario demand --episode 20 \
        --override flow=720 --stages

With ``--no-safe-pairs`` (for such a planner) it then prints, for the CAV decisions with no
safe action, which pair the safety assessment of what the planner was given
(``safety.assess`` of the decision's snapshot: the planner's view, not the hidden world)
finds riskiest for that CAV, by its kind: ``same lane`` (one lane of
one section: the ring, or one arm's entry line and arc, or its exit arc and line),
``parallel lanes`` (the two lanes of one section), ``merge or crossing`` (any other pair), or
``none over threshold`` (no pair of the CAV's risk over its threshold now: the verdict came
from the prediction of the held action, the yield rule or the road boundary). Per kind: the
decisions, their share, the share whose other vehicle is an HDV, and the medians of the
pair's distance and safe distance [m]; under ``merge or crossing``, the stages of the CAV
and of the other vehicle (and, when both are off the ring, whether on one arm, ``=``, or
two, ``x``), most frequent first, after the total of the pairs on one arm.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter

import numpy as np

import planners
from roundabout_bench.cli import parse_override
from roundabout_env.env import RoundaboutParallelEnv, Snapshot
from roundabout_env.episode import episode_seed
from roundabout_env.geometry import ENTRY_ARC, ENTRY_LINE, EXIT_ARC, EXIT_LINE, RING
from roundabout_env.safety import assess
from roundabout_env.scenarios import PRESETS, make_params
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_V,
    I_ARM_IN,
    I_ARM_OUT,
    I_IS_CAV,
    I_LANE,
    I_STAGE,
    I_STATUS,
)
from roundabout_env.streams import planner_seed

STANDING = 0.1
"""Speed below which a vehicle counts as standing [m/s]."""
STAGES = ((ENTRY_LINE, "entry line"), (ENTRY_ARC, "entry arc"), (RING, "ring"),
          (EXIT_ARC, "exit arc"), (EXIT_LINE, "exit line"))
"""The stages of a route, in order, with their names in the ``--stages`` table."""
STAGE_ROW = {stage: k for k, (stage, _) in enumerate(STAGES)}
"""Column of each stage in :attr:`StageTally.sums`."""
STAGE_NAME = dict(STAGES)
"""Name of each stage."""


class StageTally:
    """Where the CAVs spend their time: per stage, CAV steps, standing, speed, unsafe decisions.

    Rows of :attr:`sums` ``[5, N_STAGES]``: CAV-steps, standing CAV-steps, sum of the speeds
    [m/s], decisions with a known safety verdict, decisions without a safe action.
    """

    def __init__(self) -> None:
        self.sums = np.zeros((5, len(STAGES)))
        self.cavs: set[tuple[int, str]] = set()
        """The ``(episode, agent)`` seen on the road so far."""

    def add(self, snapshot: Snapshot, safe: dict[str, bool] | None, episode: int = 0) -> None:
        """Count the step that starts from ``snapshot`` of episode ``episode``.

        ``safe``: the planner's verdict per agent for that step (``None``: not reported).
        """
        w = snapshot.state
        for agent in snapshot.agents:
            slot = snapshot.slot(agent)
            if w.i[I_STATUS, slot] != ACTIVE or w.i[I_IS_CAV, slot] != 1:
                continue
            self.cavs.add((episode, agent))
            k = STAGE_ROW[int(w.i[I_STAGE, slot])]
            v = float(w.f[F_V, slot])
            self.sums[:3, k] += (1.0, float(v < STANDING), v)
            if safe is not None and agent in safe:
                self.sums[3:, k] += (1.0, float(not safe[agent]))

    def lines(self, dt: float) -> list[str]:
        """The table: per stage, time per CAV [s], standing %, speed [m/s], no safe action %."""
        out = ["stage       s/CAV stand%  m/s nosafe%"]
        n = max(len(self.cavs), 1)
        for k, (_, name) in enumerate(STAGES):
            steps, standing, speed, judged, unsafe = self.sums[:, k]
            share = f"{100.0 * unsafe / judged:7.1f}" if judged else "    n/a"
            out.append(f"{name:<10} {steps * dt / n:6.1f} "
                       f"{100.0 * standing / max(steps, 1.0):6.1f} "
                       f"{speed / max(steps, 1.0):4.2f} {share}")
        return out


PAIR_KINDS = ("same lane", "parallel lanes", "merge or crossing", "none over threshold")
"""Rows of the ``--no-safe-pairs`` table (module docstring)."""


def section(ins: np.ndarray, v: int) -> tuple[int, int]:
    """``(stage group, arm)`` of vehicle ``v``: the ring (arm -1), one arm's entry or exit."""
    stage = int(ins[I_STAGE, v])
    if stage == RING:
        return RING, -1
    if stage in (ENTRY_LINE, ENTRY_ARC):
        return ENTRY_LINE, int(ins[I_ARM_IN, v])
    return EXIT_LINE, int(ins[I_ARM_OUT, v])


def pair_kind(ins: np.ndarray, i: int, j: int) -> str:
    """``same lane``, ``parallel lanes`` or ``merge or crossing`` (module docstring)."""
    if section(ins, i) != section(ins, j):
        return "merge or crossing"
    return "same lane" if ins[I_LANE, i] == ins[I_LANE, j] else "parallel lanes"


class NoSafePairTally:
    """The riskiest pair of each CAV decision without a safe action, by kind."""

    def __init__(self) -> None:
        self.rows: dict[str, list[tuple[float, float, float]]] = {k: [] for k in PAIR_KINDS}
        """Per kind: ``(other is an HDV, d [m], d_safe [m])`` per decision."""
        self.crossing_stages: Counter[tuple[str, str, str]] = Counter()
        """Of the ``merge or crossing`` pairs: ``(CAV's stage, other's stage, arms)`` counts,
        arms ``=`` (both off the ring, on one arm), ``x`` (two arms) or empty (one on the
        ring)."""

    def add(self, snapshot: Snapshot, safe: dict[str, bool] | None) -> None:
        """Count the decisions of the step from ``snapshot`` that had no safe action."""
        if not safe or all(safe.values()):
            return
        report = assess(snapshot)
        w = snapshot.state
        ratio = report.q / report.threshold
        for agent, ok in safe.items():
            if ok:
                continue
            slot = snapshot.slot(agent)
            mine = np.flatnonzero((report.i == slot) | (report.j == slot))
            if mine.size == 0 or ratio[mine].max() <= 1.0:
                self.rows["none over threshold"].append((np.nan, np.nan, np.nan))
                continue
            p = int(mine[np.argmax(ratio[mine])])
            other = int(report.j[p] if report.i[p] == slot else report.i[p])
            kind = pair_kind(w.i, slot, other)
            self.rows[kind].append(
                (float(w.i[I_IS_CAV, other] == 0), float(report.d[p]), float(report.d_safe[p])))
            if kind == "merge or crossing":
                (_, arm_mine), (_, arm_other) = section(w.i, slot), section(w.i, other)
                arms = "" if min(arm_mine, arm_other) < 0 else \
                    "=" if arm_mine == arm_other else "x"
                self.crossing_stages[(STAGE_NAME[int(w.i[I_STAGE, slot])],
                                      STAGE_NAME[int(w.i[I_STAGE, other])], arms)] += 1

    def lines(self) -> list[str]:
        """The table: per kind, decisions, share, other an HDV %, median d and d_safe [m]."""
        out = ["riskiest pair       decisions share%  HDV%  d m  d_safe m"]
        total = max(sum(len(r) for r in self.rows.values()), 1)
        for kind in PAIR_KINDS:
            rows = np.array(self.rows[kind]).reshape(-1, 3)
            if kind == "none over threshold" or not len(rows):
                out.append(f"{kind:<19} {len(rows):9d} {100.0 * len(rows) / total:6.1f}")
                continue
            hdv, d, d_safe = 100.0 * rows[:, 0].mean(), *np.median(rows[:, 1:], axis=0)
            out.append(f"{kind:<19} {len(rows):9d} {100.0 * len(rows) / total:6.1f} "
                       f"{hdv:5.1f} {d:4.1f} {d_safe:9.1f}")
            if kind == "merge or crossing":
                one_arm = sum(n for (_, _, arms), n in self.crossing_stages.items()
                              if arms == "=")
                out.append(f"  on one arm (=)    {one_arm:9d} {100.0 * one_arm / total:6.1f}")
                out += [f"  {mine} / {other} {arms:<1} {n:{24 - len(mine) - len(other)}d} "
                        f"{100.0 * n / total:6.1f}"
                        for (mine, other, arms), n in self.crossing_stages.most_common()]
        return out


def traffic_line(env: RoundaboutParallelEnv) -> str:
    """``t on_road standing exited collided`` of the env's world now."""
    w = env.world
    status = w.i[I_STATUS]
    active = status == ACTIVE
    standing = active & (w.f[F_V] < STANDING)
    return (f"{w.t:7.1f} {int(active.sum()):4d} {int(standing.sum()):4d} "
            f"{int(np.sum(status == EXITED)):4d} {int(np.sum(status == COLLIDED)):4d}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--planner", default="idm",
                        help=f"one of {planners.names()}, or NAME+shield for any of them")
    parser.add_argument("--scenario", default="case2", choices=sorted(PRESETS))
    parser.add_argument("--seed", type=int, default=0, help="the run's seed")
    parser.add_argument("--episode", type=int, action="append",
                        help="the episode's index in the run (default 0), repeatable")
    parser.add_argument("--until", type=float, default=float("inf"),
                        help="stop at this simulated time [s] (default: the episode's end)")
    parser.add_argument("--every", type=float, default=10.0,
                        help="simulated seconds between two lines [s]")
    parser.add_argument("--override", type=parse_override, action="append", default=[],
                        metavar="KEY=VALUE",
                        help="a scenario or model field (JSON value), repeatable")
    parser.add_argument("--option", type=parse_override, action="append", default=[],
                        metavar="KEY=VALUE", help="a field of the planner (JSON value), repeatable")
    parser.add_argument("--stages", action="store_true",
                        help="then print where the CAVs spent their time (module docstring)")
    parser.add_argument("--no-safe-pairs", action="store_true",
                        help="then print the riskiest pairs of the decisions with no safe "
                             "action (module docstring)")
    args = parser.parse_args(argv)
    if not args.every > 0:
        raise SystemExit(f"--every must be > 0 s, got {args.every}")
    try:
        params = make_params(args.scenario, **dict(args.override))
        planner = planners.make(args.planner, **dict(args.option))
        env = RoundaboutParallelEnv.from_params(params)
    except ValueError as err:
        raise SystemExit(str(err)) from err
    except TypeError as err:  # a planner factory that does not take an --option
        raise SystemExit(f"--option: {err}") from err
    episodes = args.episode or [0]
    tally = StageTally()
    pairs = NoSafePairTally()
    for episode in episodes:
        seed = episode_seed(args.seed, episode)
        planner.reset(planner_seed(seed))
        observations, _ = env.reset(seed=seed)
        if len(episodes) > 1:
            print(f"episode {episode}", flush=True)
        print("      t road stand exit coll", flush=True)
        next_line = 0.0
        while env.agents and env.world.t < args.until - 1e-9:
            if env.world.t >= next_line - 1e-9:
                print(traffic_line(env), flush=True)
                next_line += args.every
            snapshot = env.snapshot()
            actions = planner.act(observations, snapshot)
            if args.stages:
                tally.add(snapshot, getattr(planner, "last_safe", None), episode)
            if args.no_safe_pairs:
                pairs.add(snapshot, getattr(planner, "last_safe", None))
            observations, *_ = env.step(actions)
        print(traffic_line(env), flush=True)
    if args.stages:
        print("\n".join(tally.lines(params.dynamics.dt)), flush=True)
    if args.no_safe_pairs:
        print("\n".join(pairs.lines()), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
