"""Compare planners on the paper's experiments: records, tables and figures in one directory.

    python scripts/benchmark.py                     # default suite: case1 + case2, 15 min
    python scripts/benchmark.py --episodes 100 --out results/paper      # paper-size run
    python scripts/benchmark.py --planners mcts-d8,nash --experiments penetration,scaling
    python scripts/benchmark.py --backend ray --address auto            # on a Ray cluster
    python scripts/benchmark.py --suite stress --out results/stress     # the stress suite
    python scripts/benchmark.py --experiments stress-forced --variants forced=0.1  # one cell

Planners are registered names (``planners.names()``), such a name behind the safety shield
(``ppo+shield``, ``planners.is_known``) or ``module:attribute`` factory paths;
experiments are those of ``roundabout_bench.experiments``. Episode ``i`` of every cell
uses the seed ``episode_seed(--seed, i)``, the same for every planner and variant.

Output in ``--out``: ``episodes.jsonl`` (one record per finished episode, appended at once;
errors recorded with their traceback), ``series/*.npz`` (the per-episode figure data),
``summary.csv`` (reproducible: the same command gives the same file), ``latency.csv`` and
``summary.md`` (with wall-clock decision latency), ``figures/*.png`` and one Case 2 GIF per
planner. A rerun with the same ``--out`` skips the finished episodes, so an interrupted run
loses nothing; ``--retry-errors`` runs the error records again; ``--report-only`` redraws the
tables and figures from the directory.

Ctrl-C (SIGINT), SIGTERM (``kill PID``, a service manager, a batch system's time limit) and
SIGHUP all stop a run the same way: nothing more is submitted, the workers are terminated,
the finished episodes stay recorded, and the exit status is 128 + the signal's number (130,
143, 129). Workers also exit by themselves if this process is killed by SIGKILL.

The default suite (no ``--planners``): every planner of ``DEFAULT_PLANNERS`` that can be
constructed here, on ``case1`` and ``case2``, with the episode count that
``roundabout_bench.budget`` fits in 15 minutes on 2 cores.

``--suite NAME`` runs a named experiment list (``roundabout_bench.experiments.SUITES``)
instead of ``--experiments``. ``--suite stress`` is the failure-mode sweeps on Case 2
(``stress-forced``, ``stress-aggressive``, ``stress-reaction``), ``information`` and the two
``stress-demand`` flows; without ``--planners`` it runs ``STRESS_PLANNERS`` (those that can
be constructed here), and without ``--episodes`` / ``--demand-episodes`` the counts of
``budget.STRESS_EPISODES`` / ``budget.STRESS_DEMAND_EPISODES`` (sized for about an hour on 2
cores). ``--demand-episodes N`` (any run) sets the episodes per cell of the experiments on
the ``demand`` preset, which cost several times a Case 2 episode:

    python scripts/benchmark.py --suite stress --episodes 100 --demand-episodes 30
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import signal
import sys
import time
from pathlib import Path
from types import FrameType

import planners
from roundabout_bench import backends, budget
from roundabout_bench.cli import parse_override
from roundabout_bench.experiments import DEFAULT_EXPERIMENTS, EXPERIMENTS, STRESS_PLANNERS, SUITES
from roundabout_bench.figures import draw_all
from roundabout_bench.jobs import DEMAND_SCENARIO, Job, make_jobs
from roundabout_bench.progress import Progress
from roundabout_bench.runner import Outcome, error_record, execute, make_planner, render_gif
from roundabout_bench.store import Store
from roundabout_bench.summary import write_summary
from roundabout_env.scenarios import make_params

DEFAULT_PLANNERS = ("mcts-d8", "mcts-d3", "mcts-baseline", "nash", "stackelberg", "ppo", "sac",
                    "idm")
"""Planners of the default suite (``mcts``, the configurable MCTS, is left to ``--planners``)."""
GIF_EXPERIMENT = "case2"
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP")
                     if hasattr(signal, name))
"""Signals that stop a run as Ctrl-C does (SIGHUP does not exist on Windows)."""


class Terminated(KeyboardInterrupt):
    """Raised by a stop signal's handler, so that it takes Ctrl-C's path.

    Args:
        signum: the signal's number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _constructible(names: tuple[str, ...], suite: str) -> list[str]:
    usable = []
    for name in names:
        try:
            make_planner(name)
        except Exception as exc:
            sys.stderr.write(f"{suite} suite: skipping planner {name!r} "
                             f"({type(exc).__name__}: {exc})\n")
        else:
            usable.append(name)
    return usable


def _gif_path(out: Path, job: Job) -> Path:
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", job.planner)
    return out / "figures" / f"{safe}_{job.experiment}_ep{job.episode}.gif"


def _run_gifs(args: argparse.Namespace, jobs: list[Job], store: Store) -> None:
    items = [(j, str(_gif_path(args.out, j))) for j in jobs
             if j.experiment == GIF_EXPERIMENT and j.episode == 0
             and store.records.get(j.key, {}).get("error", "missing") is None
             and not _gif_path(args.out, j).exists()]
    for (job, path), _, error in backends.run(render_gif, items, args.backend, args.workers,
                                              args.address):
        if error is not None:
            sys.stderr.write(f"GIF of {job.key} failed: {type(error).__name__}: {error}\n")
        else:
            sys.stderr.write(f"wrote {path}\n")


def _run_episodes(args: argparse.Namespace, jobs: list[Job], store: Store) -> None:
    todo = [j for j in jobs if j.key not in store.records]
    progress = Progress(jobs, set(store.records), disable=args.no_progress)
    try:
        for job, outcome, error in backends.run(execute, todo, args.backend, args.workers,
                                                args.address):
            if error is not None:
                outcome = Outcome(job.key, error_record(job, error, 0.0), None)
            record = store.append(outcome)
            progress.update(job, record["error"] is not None)
    finally:
        progress.close()


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--planners", type=_split,
                        help=f"comma-separated; registered: {', '.join(planners.names())} "
                             "(or NAME+shield for any of them, or module:attribute); "
                             "default: the default suite's")
    chosen = parser.add_mutually_exclusive_group()
    chosen.add_argument("--experiments", type=_split,
                        help=f"comma-separated, of {', '.join(EXPERIMENTS)}; default "
                             f"{','.join(DEFAULT_EXPERIMENTS)}")
    chosen.add_argument("--suite", choices=SUITES,
                        help="a named experiment list: " + "; ".join(
                            f"{k}: {','.join(v)}" for k, v in SUITES.items())
                        + f" (stress: planners {','.join(STRESS_PLANNERS)} by default)")
    parser.add_argument("--variants", type=_split,
                        help="comma-separated variant names: run only these cells of the "
                             "experiments (e.g. forced=0.1,delay=1.5); default: all")
    parser.add_argument("--episodes", type=int,
                        help="episodes per cell (default: what the 15-minute budget allows; "
                             f"--suite stress: {budget.STRESS_EPISODES})")
    parser.add_argument("--demand-episodes", type=int,
                        help="episodes per cell of the experiments on the demand preset "
                             "(default: --episodes; --suite stress without --episodes: "
                             f"{budget.STRESS_DEMAND_EPISODES})")
    parser.add_argument("--seed", type=int, default=0, help="base seed S (default 0)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="parallel workers (default: the CPU count; 1 runs in-process)")
    parser.add_argument("--out", type=Path, default=Path("results/benchmark"),
                        help="output directory (default results/benchmark)")
    parser.add_argument("--backend", choices=backends.BACKENDS, default="local")
    parser.add_argument("--address", help="Ray cluster address (with --backend ray)")
    parser.add_argument("--override", type=parse_override, action="append", default=[],
                        metavar="KEY=VALUE",
                        help="config override for every experiment (JSON value), repeatable")
    parser.add_argument("--retry-errors", action="store_true",
                        help="run the episodes with error records again")
    parser.add_argument("--report-only", action="store_true",
                        help="only rewrite tables and figures from --out")
    parser.add_argument("--no-figures", action="store_true", help="no PNG figures")
    parser.add_argument("--no-gif", action="store_true", help="no Case 2 GIFs")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    stress = args.suite == "stress"
    if args.experiments is None:
        args.experiments = list(SUITES[args.suite or "default"])
    for name in args.experiments:
        if name not in EXPERIMENTS:
            parser.error(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    if args.planners is None:
        names = (_constructible(STRESS_PLANNERS, "stress") if stress
                 else _constructible(DEFAULT_PLANNERS, "default"))
    else:
        names = args.planners
        for name in names:
            if ":" not in name and not planners.is_known(name):
                parser.error(f"unknown planner {name!r}; registered: "
                             f"{', '.join(planners.names())} (or give module:attribute)")
    if not names:
        parser.error("no planner to run")
    cells = len({(e, v.name) for e in DEFAULT_EXPERIMENTS for v in EXPERIMENTS[e].variants})
    default_n = budget.default_episodes(DEFAULT_PLANNERS, cells)
    if stress and args.episodes is None:
        episodes = budget.STRESS_EPISODES
        demand_episodes = (budget.STRESS_DEMAND_EPISODES if args.demand_episodes is None
                           else args.demand_episodes)
    else:
        episodes = args.episodes if args.episodes is not None else default_n
        demand_episodes = args.demand_episodes
    extra = dict(args.override)
    try:
        jobs = make_jobs(names, args.experiments, episodes, args.seed, extra, demand_episodes,
                         args.variants)
        for job in {(j.scenario, json.dumps(j.overrides, sort_keys=True)): j
                    for j in jobs}.values():
            make_params(job.scenario, **job.overrides)
    except ValueError as exc:
        parser.error(str(exc))
    store = Store(args.out)
    store.open()
    if args.retry_errors:
        sys.stderr.write(f"dropped {store.drop_errors()} error records to run them again\n")
    todo = [j for j in jobs if j.key not in store.records]
    n_cells = len({(j.experiment, j.variant) for j in jobs})
    rest = sum(budget.job_cost(j.planner, j.scenario, j.overrides.get("flow"))
               for j in todo) / args.workers + budget.FIXED_S
    demand = any(j.scenario == DEMAND_SCENARIO for j in jobs)
    counts = (f"{episodes}, demand cells {demand_episodes}"
              if demand and demand_episodes not in (None, episodes) else f"{episodes}")
    sys.stderr.write(
        f"{len(jobs)} episodes ({', '.join(names)} x {n_cells} cells x {counts}), "
        f"{len(jobs) - len(todo)} already in {args.out}; estimate for the rest: "
        f"{rest / 60:.1f} min on {args.workers} workers (measured or assumed episode costs "
        "of roundabout_bench/budget.py)\n")
    if not args.report_only:
        try:
            _run_episodes(args, jobs, store)
            if not args.no_gif and GIF_EXPERIMENT in args.experiments:
                _run_gifs(args, jobs, store)
        except KeyboardInterrupt as exc:
            signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
            sys.stderr.write(f"\ninterrupted by {signal.Signals(signum).name}: "
                             f"{len(store.records)} episodes are in {store.path}; rerun the "
                             "same command to continue\n")
            return 128 + signum
    command = "python scripts/benchmark.py " + " ".join(shlex.quote(a) for a in argv)
    rows = write_summary(args.out, jobs, store, command.strip())
    if not args.no_figures:
        draw_all(args.out, jobs, store)
    errors = sum(r["errors"] for r in rows)
    sys.stdout.write((args.out / "summary.md").read_text())
    sys.stderr.write(
        f"\nwrote {args.out}/summary.csv, latency.csv, summary.md"
        f"{'' if args.no_figures else ', figures/'} in {time.perf_counter() - start:.0f} s\n")
    if errors:
        sys.stderr.write(f"{errors} episodes have error records (see 'error' in "
                         f"{store.path}); --retry-errors runs them again\n")
    if args.episodes is None and stress:
        sys.stderr.write(
            f"stress suite: {episodes} episodes per Case 2 cell and {demand_episodes} per "
            "demand cell (estimated "
            f"{budget.stress_estimate(STRESS_PLANNERS, episodes, demand_episodes) / 60:.0f} "
            "min on 2 cores with every stress planner)\n")
    if args.episodes is None and not stress:
        paper = budget.estimate(DEFAULT_PLANNERS, cells, budget.PAPER_EPISODES)
        sys.stderr.write(
            f"default suite: {default_n} episodes per cell (budget "
            f"{budget.BUDGET_S / 60:.0f} min on {budget.REFERENCE_CORES} cores, estimated "
            f"{budget.estimate(DEFAULT_PLANNERS, cells, default_n) / 60:.1f} min with every "
            f"default planner). Paper size ({budget.PAPER_EPISODES} episodes per cell, "
            f"estimated {paper / 3600:.1f} h):\n  python scripts/benchmark.py --episodes "
            f"{budget.PAPER_EPISODES} --out results/paper\n")
    return 0


if __name__ == "__main__":
    # Here rather than in main(), so that a caller of main() keeps its own handlers.
    for stop_signal in STOP_SIGNALS:
        signal.signal(stop_signal, _raise_terminated)
    sys.exit(main())
