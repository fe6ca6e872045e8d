"""``summary.csv``, ``summary.md`` and ``latency.csv`` from the records of a run's jobs.

``summary.csv`` holds only figures that are a function of the seeds (the same command twice
writes the same file, byte for byte, as long as every planner is deterministic for the seed
its ``reset`` gets: a wall-clock search budget would break that); wall-clock decision
latency goes to ``latency.csv`` and into ``summary.md``, which are not reproducible. One row
per planner, experiment and variant (``default`` for single-cell experiments), in the order
of the command.

Definitions (CAVs only; rates are fractions):

* ``collision_rate``: share of episodes with a collision involving a CAV, with its 95% Wilson
  interval ``collision_rate_ci_low`` / ``_high``.
* ``pet_violation_rate``: PET < 1 s events over conflict events involving a CAV, pooled over
  the episodes, with a 95% Wilson interval over the events (treated as independent).
* ``avg_speed_mean`` / ``_std`` and ``trajectory_deviation_mean`` / ``_std``: mean and
  standard deviation of the CAV speed [m/s] and of its lateral offset ``|e|`` from the
  reference centreline [m] over every active CAV step of every episode (our reading of the
  paper's "mean +- std").
* ``min_distance``: least footprint distance between a CAV and any vehicle over all episodes
  [m]; ``min_distance_mean`` / ``_std``: of the per-episode least distances.
* ``cav_exited_share``: CAVs that left at their exit over CAVs that entered.
* ``min_ttc_median``: median over the episodes of the episode's least CAV time-to-collision
  as a follower (``per_cav`` ``min_ttc``, :func:`roundabout_env.metrics.ttc`) [s]; an
  episode in which no CAV ever closes in on a leader counts as infinite (``inf`` when at
  least half are such).
* ``min_ttc_below_share``: share of episodes whose least CAV TTC is below
  :data:`TTC_THRESHOLD` (1.5 s), with its 95% Wilson interval ``_ci_low`` / ``_ci_high``.
* ``cav_delay_ratio_mean``: mean over the CAVs that exited (pooled over the episodes) of
  travel time over free-flow travel time, the distance the CAV drove on the road divided by
  the CAVs' desired speed ``DynamicsConfig.v_des`` (``per_cav`` ``free_flow_time``) [-]:
  1 is driving the route at ``v_des`` throughout (start-up from a lower speed included in
  the delay; below 1 means faster than ``v_des``). ``cav_delay_mean``: the mean of travel
  time minus free-flow travel time over the same CAVs [s].
* ``throughput_veh_h``: vehicles (CAVs and HDVs) that left at their exit per hour of
  simulated time, pooled (total exits over total episode duration) [veh/h]. On ``demand``
  the episode runs past the arrival window (120 s of arrivals, 180 s limit), so compare
  it with ``4 * flow * 120 / duration``; on fixed-count scenarios ``exited_share`` is the
  analogue.
* ``exited_share``: vehicles (CAVs and HDVs) that left at their exit over those that
  entered, pooled over the episodes.
* ``intervention_share``: share of the agent decisions in which the safety shield replaced
  the planner's action (``planners.shield``; the records' ``decision_counts``,
  ``interventions`` over ``agents``, pooled over the episodes; empty for a planner without a
  shield); ``forced_share``: share in which no action was safe (the shield's candidates, or
  the MCTS's at the root: ``forced_agents`` of its ``last_stats``; empty for the other
  planners).
* ``episodes``: finished episodes; ``errors``: error records (not in any other column).
* ``paper_*``: the paper's published values (``roundabout_bench.paper``), empty where it
  has none.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from roundabout_bench.jobs import Job
from roundabout_bench.paper import PAPER_COLUMNS, PAPER_LATENCY_MS, paper_values
from roundabout_bench.stats import mean_std, pooled, wilson
from roundabout_bench.store import Store

SUMMARY_COLUMNS = (
    "planner", "experiment", "variant", "episodes", "errors",
    "collision_rate", "collision_rate_ci_low", "collision_rate_ci_high",
    "pet_violation_rate", "pet_violation_rate_ci_low", "pet_violation_rate_ci_high",
    "pet_events", "pet_violations",
    "avg_speed_mean", "avg_speed_std", "trajectory_deviation_mean", "trajectory_deviation_std",
    "min_distance", "min_distance_mean", "min_distance_std", "cav_exited_share",
    "cav_travel_time_mean", "collisions_c2c", "collisions_c2h", "collisions_h2h",
    "min_ttc_median", "min_ttc_below_share", "min_ttc_below_share_ci_low",
    "min_ttc_below_share_ci_high", "cav_delay_ratio_mean", "cav_delay_mean",
    "throughput_veh_h", "exited_share", "intervention_share", "forced_share",
    *PAPER_COLUMNS)
LATENCY_COLUMNS = ("planner", "experiment", "variant", "episodes", "decisions",
                   "decision_latency_median_ms", "decision_latency_p95_ms",
                   "decision_latency_mean_ms", "episode_wall_time_median_s",
                   "paper_decision_latency_mean_ms")

Cell = tuple[str, str, str]
TTC_THRESHOLD = 1.5
"""Least time-to-collision below which an episode counts in ``min_ttc_below_share`` [s]."""


def cells(jobs: Sequence[Job]) -> dict[Cell, list[Job]]:
    """The jobs of each cell, cells in first-appearance order, jobs by episode."""
    out: dict[Cell, list[Job]] = {}
    for job in sorted(jobs, key=lambda j: j.episode):
        out.setdefault(job.cell, []).append(job)
    order = list(dict.fromkeys(j.cell for j in jobs))
    return {c: out[c] for c in order}


def cell_records(jobs: Sequence[Job], records: dict[str, dict[str, Any]]
                 ) -> list[dict[str, Any]]:
    """The existing records of ``jobs``, in episode order."""
    return [records[j.key] for j in jobs if j.key in records]


def _cav_min_distance(record: dict[str, Any]) -> float | None:
    values = [c["min_distance"] for c in record["metrics"]["per_cav"]
              if c["min_distance"] is not None]
    return min(values) if values else None


def _cav_min_ttc(metrics: dict[str, Any]) -> float:
    """The episode's least CAV TTC [s], ``inf`` when no CAV ever closed in on a leader."""
    values = [c["min_ttc"] for c in metrics["per_cav"] if c["min_ttc"] is not None]
    return min(values, default=math.inf)


def _exited(metrics: dict[str, Any]) -> int:
    """Vehicles that left at their exit (from the share in records older than ``n_exited``)."""
    if "n_exited" in metrics:
        return metrics["n_exited"]
    return round((metrics["exit_share"] or 0.0) * metrics["n_vehicles"])


def _efficiency(metrics: list[dict[str, Any]]) -> dict[str, Any]:
    """The TTC, delay and throughput columns (see the module docstring)."""
    ttcs = [_cav_min_ttc(m) for m in metrics]
    below = sum(t < TTC_THRESHOLD for t in ttcs)
    pairs = [(c["travel_time"], c["free_flow_time"]) for m in metrics for c in m["per_cav"]
             if c["travel_time"] is not None and c.get("free_flow_time")]
    duration = sum(m["duration"] for m in metrics)
    entered = sum(m["n_vehicles"] for m in metrics)
    exited = sum(_exited(m) for m in metrics)
    low, high = wilson(below, len(ttcs))
    return {"min_ttc_median": float(np.median(ttcs)) if ttcs else None,
            "min_ttc_below_share": below / len(ttcs) if ttcs else None,
            "min_ttc_below_share_ci_low": low, "min_ttc_below_share_ci_high": high,
            "cav_delay_ratio_mean": mean_std([t / f for t, f in pairs])[0],
            "cav_delay_mean": mean_std([t - f for t, f in pairs])[0],
            "throughput_veh_h": 3600.0 * exited / duration if duration > 0 else None,
            "exited_share": exited / entered if entered else None}


def _shield_shares(records: list[dict[str, Any]]) -> dict[str, float | None]:
    """``intervention_share`` and ``forced_share`` (module docstring).

    Each is ``None`` unless the planner reported its count (``interventions``: a shield;
    ``forced_agents``: a shield or the MCTS) beside the ``agents`` decided.
    """
    counts = [r["decision_counts"] for r in records if "agents" in r.get("decision_counts", {})]
    agents = sum(c["agents"] for c in counts)
    shares: dict[str, float | None] = {}
    for share, key in (("intervention_share", "interventions"),
                       ("forced_share", "forced_agents")):
        have = agents > 0 and any(key in c for c in counts)
        shares[share] = sum(c.get(key, 0.0) for c in counts) / agents if have else None
    return shares


def summary_row(cell: Cell, recs: list[dict[str, Any]]) -> dict[str, Any]:
    """One ``summary.csv`` row from the cell's records (see the module docstring)."""
    ok = [r for r in recs if r["error"] is None]
    metrics = [r["metrics"] for r in ok]
    n = len(ok)
    collided = sum(bool(m["cav_collision"]) for m in metrics)
    events = sum(m["pet_cav"]["events"] for m in metrics)
    violations = sum(m["pet_cav"]["violations"] for m in metrics)
    speed = pooled(r["cav_speed"] for r in ok)
    dev = pooled(r["cav_deviation"] for r in ok)
    dists = [d for d in map(_cav_min_distance, ok) if d is not None]
    per_cav = [c for m in metrics for c in m["per_cav"]]
    travel = [c["travel_time"] for c in per_cav if c["travel_time"] is not None]
    planner, experiment, variant = cell
    row = {"planner": planner, "experiment": experiment, "variant": variant, "episodes": n,
           "errors": len(recs) - n,
           "collision_rate": collided / n if n else None,
           "collision_rate_ci_low": wilson(collided, n)[0],
           "collision_rate_ci_high": wilson(collided, n)[1],
           "pet_violation_rate": violations / events if events else None,
           "pet_violation_rate_ci_low": wilson(violations, events)[0],
           "pet_violation_rate_ci_high": wilson(violations, events)[1],
           "pet_events": events, "pet_violations": violations,
           "avg_speed_mean": speed[0], "avg_speed_std": speed[1],
           "trajectory_deviation_mean": dev[0], "trajectory_deviation_std": dev[1],
           "min_distance": min(dists) if dists else None,
           "min_distance_mean": mean_std(dists)[0], "min_distance_std": mean_std(dists)[1],
           "cav_exited_share": (sum(c["exited"] for c in per_cav) / len(per_cav)
                                if per_cav else None),
           "cav_travel_time_mean": mean_std(travel)[0],
           "collisions_c2c": sum(m["collisions"]["C2C"] for m in metrics),
           "collisions_c2h": sum(m["collisions"]["C2H"] for m in metrics),
           "collisions_h2h": sum(m["collisions"]["H2H"] for m in metrics),
           **_efficiency(metrics), **_shield_shares(ok)}
    return {**row, **paper_values(planner, experiment, variant)}


def latency_row(cell: Cell, recs: list[dict[str, Any]], store: Store) -> dict[str, Any]:
    """One ``latency.csv`` row: decision latency pooled over every decision of the cell."""
    ok = [r for r in recs if r["error"] is None]
    times = (np.concatenate([store.series(r)["decision_times"] for r in ok]) * 1e3
             if ok else np.empty(0))
    walls = [r["timing"]["wall_time_s"] for r in ok]
    planner, experiment, variant = cell
    return {"planner": planner, "experiment": experiment, "variant": variant,
            "episodes": len(ok), "decisions": int(times.size),
            "decision_latency_median_ms": float(np.median(times)) if times.size else None,
            "decision_latency_p95_ms": float(np.percentile(times, 95)) if times.size else None,
            "decision_latency_mean_ms": float(times.mean()) if times.size else None,
            "episode_wall_time_median_s": float(np.median(walls)) if walls else None,
            "paper_decision_latency_mean_ms": PAPER_LATENCY_MS.get(cell)}


def _csv_value(value: Any) -> str:
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def write_csv(path: Path, columns: Sequence[str], rows: list[dict[str, Any]]) -> None:
    """Write ``rows`` with exactly ``columns`` (floats at full precision, ``None`` empty)."""
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_csv_value(row[c]) for c in columns])


def _pct(x: float | None) -> str:
    return "" if x is None else f"{100 * x:.1f}"


def _rate(row: dict[str, Any], name: str) -> str:
    if row[name] is None:
        return "n/a"
    return (f"{_pct(row[name])} [{_pct(row[name + '_ci_low'])}, "
            f"{_pct(row[name + '_ci_high'])}]")


def _pm(mean: float | None, std: float | None, digits: int = 2) -> str:
    if mean is None:
        return ""
    return f"{mean:.{digits}f}" + ("" if std is None else f" ± {std:.{digits}f}")


def _num(x: float | None, digits: int = 1) -> str:
    return "" if x is None else f"{x:.{digits}f}"


def markdown(rows: list[dict[str, Any]], latency: list[dict[str, Any]], command: str) -> str:
    """``summary.md``: the main figures and the latency side by side with the paper's."""
    head = ("| planner | experiment | variant | episodes (errors) | collision % [95% CI] | "
            "paper | PET < 1 s % [95% CI] (events) | paper | speed m/s | paper | "
            "deviation m | paper | min distance m (mean ± std) | CAVs exited % | "
            "latency median / p95 ms |")
    lines = ["# Benchmark summary", "", f"Command: `{command}`", "", head,
             "|" + " --- |" * (head.count("|") - 1)]
    for row, lat in zip(rows, latency, strict=True):
        lines.append(
            f"| {row['planner']} | {row['experiment']} | {row['variant']} | "
            f"{row['episodes']} ({row['errors']}) | {_rate(row, 'collision_rate')} | "
            f"{_pct(row['paper_collision_rate'])} | "
            f"{_rate(row, 'pet_violation_rate')} ({row['pet_events']}) | "
            f"{_pct(row['paper_pet_violation_rate'])} | "
            f"{_pm(row['avg_speed_mean'], row['avg_speed_std'])} | "
            f"{_pm(row['paper_avg_speed_mean'], row['paper_avg_speed_std'])} | "
            f"{_pm(row['trajectory_deviation_mean'], row['trajectory_deviation_std'])} | "
            f"{_pm(row['paper_trajectory_deviation_mean'], row['paper_trajectory_deviation_std'])}"
            f" | {_pm(row['min_distance_mean'], row['min_distance_std'])} | "
            f"{_pct(row['cav_exited_share'])} | "
            f"{_num(lat['decision_latency_median_ms'], 2)} / "
            f"{_num(lat['decision_latency_p95_ms'], 2)} |")
    lines += ["", "Rates over episodes (collisions) and over conflict events involving a CAV "
              "(PET); speed and deviation are mean ± std over every active CAV step. "
              "`paper` columns are the paper's published values (empty: not published). "
              "Latency is wall-clock time per decision on the machine that ran this "
              "(also in `latency.csv`); everything else is in `summary.csv` and is "
              "reproducible for the seed.", ""]
    return "\n".join(lines + _stress_table(rows))


def _stress_table(rows: list[dict[str, Any]]) -> list[str]:
    """The second table of ``summary.md``: safety margins and efficiency."""
    head = ("| planner | experiment | variant | collision % [95% CI] | PET < 1 s % | "
            f"min TTC s (median) | TTC < {TTC_THRESHOLD:g} s % of episodes [95% CI] | "
            "CAV delay (travel / free-flow time) | CAV delay s | throughput veh/h | "
            "vehicles exited % | shield interventions % | no safe action % |")
    lines = ["## Safety margins and efficiency", "", head,
             "|" + " --- |" * (head.count("|") - 1)]
    for row in rows:
        lines.append(
            f"| {row['planner']} | {row['experiment']} | {row['variant']} | "
            f"{_rate(row, 'collision_rate')} | {_pct(row['pet_violation_rate']) or 'n/a'} | "
            f"{_num(row['min_ttc_median'], 2)} | {_rate(row, 'min_ttc_below_share')} | "
            f"{_num(row['cav_delay_ratio_mean'], 2)} | {_num(row['cav_delay_mean'], 1)} | "
            f"{_num(row['throughput_veh_h'], 0)} | {_pct(row['exited_share'])} | "
            f"{_pct(row['intervention_share'])} | {_pct(row['forced_share'])} |")
    lines += ["", "Least CAV time-to-collision as a follower per episode (median over the "
              "episodes; `inf`: no CAV closed in on a leader in at least half of them) and the "
              f"share of episodes where it fell below {TTC_THRESHOLD:g} s; CAV delay: travel "
              "time over, and minus, the CAV's free-flow travel time (the distance it drove "
              "at the desired speed `v_des`), over the CAVs that exited; throughput: vehicles "
              "exited per hour of simulated time; vehicles exited: share of the vehicles "
              "(CAVs and HDVs) that entered; shield interventions: share of the agent "
              "decisions whose action the safety shield replaced (planners with a shield "
              "only); no safe action: share of the agent decisions in which none of the "
              "agent's actions passed the safety validation (the shield's, or the MCTS's at "
              "its root, where it then takes its least risky action).", ""]
    return lines


def write_summary(out_dir: Path, jobs: Sequence[Job], store: Store,
                  command: str) -> list[dict[str, Any]]:
    """Write ``summary.csv``, ``latency.csv`` and ``summary.md``; returns the summary rows."""
    rows, latency = [], []
    for cell, cell_jobs in cells(jobs).items():
        recs = cell_records(cell_jobs, store.records)
        rows.append(summary_row(cell, recs))
        latency.append(latency_row(cell, recs, store))
    write_csv(out_dir / "summary.csv", SUMMARY_COLUMNS, rows)
    write_csv(out_dir / "latency.csv", LATENCY_COLUMNS, latency)
    (out_dir / "summary.md").write_text(markdown(rows, latency, command))
    return rows
