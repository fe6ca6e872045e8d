"""The benchmark's PNG figures, drawn from an output directory alone (records and series).

Per single-cell experiment (``case1``, ``case2``): ``velocity_<exp>.png`` (mean CAV speed
over time with 95% confidence bands, per planner and CAV), ``deviation_<exp>.png`` (mean
trajectory deviation per CAV and planner, error bars one standard deviation over episodes),
``pet_<exp>.png`` (PET distribution per planner with the 1 s line and the violation share),
``controls_<exp>.png`` (acceleration and yaw-rate heatmaps over time per CAV, first
finished episode of each planner). Per sweep: ``pet_vs_penetration.png``,
``<ablation>.png`` / ``demand.png`` (collision and PET violation rates per variant with
95% Wilson intervals, the paper's values as black markers) and ``latency_vs_n.png``
(decision latency median and p95 vs the number of CAVs; wall clock). ``capacity.png``
(:func:`capacity_figure`, drawn by ``scripts/capacity.py``): entry flow per lane and in total
against the circulating flow, with the HCM curves.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from roundabout_bench.capacity import hcm6_two_lane, hcm2010_two_lane
from roundabout_bench.experiments import EXPERIMENTS, Experiment
from roundabout_bench.jobs import Job
from roundabout_bench.stats import mean_band, mean_std
from roundabout_bench.store import Store
from roundabout_bench.summary import cell_records, cells, latency_row, summary_row

PET_MAX_S = 8.0
"""Right edge of the PET histograms; larger PETs go to the last bin [s]."""
MAX_CAVS_PLOTTED = 8


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _hide_unused(axes: Any, n_used: int) -> None:
    """Hide the panels of a grid beyond the first ``n_used``."""
    for ax in list(axes.flat)[n_used:]:
        ax.set_visible(False)


def _save(fig: Any, path: Path) -> None:
    """Lay out, write (PNG, 110 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)


def _ok(jobs: Sequence[Job], store: Store) -> list[dict[str, Any]]:
    return [r for r in cell_records(jobs, store.records) if r["error"] is None]


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 4)
    return math.ceil(n / cols), cols


def _stack(arrays: list[np.ndarray], column: int) -> np.ndarray:
    """``[n, T_max]`` of column ``column`` of each ``[T, C]`` array, ``nan``-padded."""
    t_max = max(a.shape[0] for a in arrays)
    out = np.full((len(arrays), t_max), np.nan)
    for k, a in enumerate(arrays):
        if column < a.shape[1]:
            out[k, :a.shape[0]] = a[:, column]
    return out


def velocity_profiles(exp: Experiment, by_planner: dict[str, list[dict[str, Any]]],
                      store: Store, path: Path) -> None:
    """Mean CAV speed over time with 95% bands, one panel per planner."""
    plt = _plt()
    rows, cols = _grid(len(by_planner))
    fig, axes = plt.subplots(rows, cols, figsize=(max(7.0, 4.2 * cols), 3.2 * rows + 0.4),
                             squeeze=False, sharey=True)
    for ax, (planner, recs) in zip(axes.flat, by_planner.items(), strict=False):
        series = [store.series(r) for r in recs]
        if series:
            dt = float(series[0]["t"][1] - series[0]["t"][0]) if series[0]["t"].size > 1 else 1
            n_cav = min(max(s["v"].shape[1] for s in series), MAX_CAVS_PLOTTED)
            for c in range(n_cav):
                mean, low, high = mean_band(_stack([s["v"] for s in series], c))
                t = np.arange(mean.size) * dt
                ax.plot(t, mean, lw=1.3, label=f"CAV {c + 1}")
                ax.fill_between(t, low, high, alpha=0.2)
            ax.legend(fontsize=7)
        ax.set_title(f"{planner} ({len(series)} episodes)", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("speed [m/s]")
    _hide_unused(axes, len(by_planner))
    fig.suptitle(f"{exp.description}: CAV speed, mean and 95% confidence band", fontsize=10)
    _save(fig, path)


def deviation_bars(exp: Experiment, by_planner: dict[str, list[dict[str, Any]]],
                   path: Path) -> None:
    """Mean trajectory deviation per CAV (groups) and planner (bars), +- 1 std over episodes."""
    plt = _plt()
    n_cav = min(max((len(r["metrics"]["per_cav"]) for recs in by_planner.values()
                     for r in recs), default=0), MAX_CAVS_PLOTTED)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.4 * n_cav + 2), 4))
    width = 0.8 / max(1, len(by_planner))
    for k, (planner, recs) in enumerate(by_planner.items()):
        means, stds = [], []
        for c in range(n_cav):
            values = [r["metrics"]["per_cav"][c]["mean_deviation"] for r in recs
                      if c < len(r["metrics"]["per_cav"])
                      and r["metrics"]["per_cav"][c]["mean_deviation"] is not None]
            m, s = mean_std(values)
            means.append(np.nan if m is None else m)
            stds.append(0.0 if s is None else s)
        x = np.arange(n_cav) + (k - (len(by_planner) - 1) / 2) * width
        low = np.minimum(np.nan_to_num(means), stds)  # |e| >= 0: the bar stops at zero
        ax.bar(x, means, width, yerr=np.array([low, stds]), capsize=3, label=planner)
    ax.set_xticks(np.arange(n_cav), [f"CAV {c + 1}" for c in range(n_cav)])
    ax.set_ylabel("mean trajectory deviation |e| [m]")
    ax.set_title(f"{exp.description}: trajectory deviation per CAV (+- 1 std over episodes, "
                 "cut at 0)",
                 fontsize=9)
    ax.legend(fontsize=7)
    _save(fig, path)


def pet_distributions(exp: Experiment, by_planner: dict[str, list[dict[str, Any]]],
                      store: Store, path: Path, threshold: float = 1.0) -> None:
    """PET histogram of the CAV conflict events per planner, 1 s line, violation share."""
    plt = _plt()
    rows, cols = _grid(len(by_planner))
    fig, axes = plt.subplots(rows, cols, figsize=(max(7.0, 4.2 * cols), 3.0 * rows + 0.4),
                             squeeze=False)
    bins = np.linspace(0.0, PET_MAX_S, 33)
    for ax, (planner, recs) in zip(axes.flat, by_planner.items(), strict=False):
        pets = np.concatenate([store.series(r)["pet"] for r in recs] or [np.empty(0)])
        if pets.size:
            ax.hist(np.minimum(pets, PET_MAX_S - 1e-6), bins=bins, color="tab:blue",
                    alpha=0.8)
            share = f"{100 * np.mean(pets < threshold):.1f}% < {threshold:g} s"
        else:
            share = "no conflict events"
        ax.axvline(threshold, color="tab:red", ls="--", lw=1.2)
        ax.set_title(f"{planner}: {share} (n = {pets.size})", fontsize=9)
        ax.set_xlabel(f"PET [s] (last bin: >= {PET_MAX_S - bins[1]:g} s)")
        ax.set_ylabel("events")
    _hide_unused(axes, len(by_planner))
    fig.suptitle(f"{exp.description}: PET of conflicts involving a CAV", fontsize=10)
    _save(fig, path)


def control_heatmaps(exp: Experiment, by_planner: dict[str, list[dict[str, Any]]],
                     store: Store, path: Path) -> None:
    """Acceleration and yaw rate over time per CAV of each planner's first finished episode."""
    plt = _plt()
    planners = [p for p, recs in by_planner.items() if recs]
    fig, axes = plt.subplots(max(1, len(planners)), 2, figsize=(11, 1.9 * max(1, len(planners))
                                                               + 0.8), squeeze=False)
    for row, planner in enumerate(planners):
        record = by_planner[planner][0]
        s = store.series(record)
        t_end = float(s["t"][-1]) if s["t"].size else 0.0
        for col, (name, label, limit) in enumerate((("accel", "acceleration [m/s²]", 3.0),
                                                    ("yaw_rate", "yaw rate [rad/s]", 1.0))):
            ax = axes[row, col]
            image = ax.imshow(s[name].T[:MAX_CAVS_PLOTTED], aspect="auto", cmap="coolwarm",
                              vmin=-limit, vmax=limit, interpolation="nearest",
                              extent=(0.0, t_end, s[name].shape[1] + 0.5, 0.5))
            ax.set_ylabel(f"{planner}\nCAV")
            ax.set_title(f"{label}, episode {record['episode']}", fontsize=8)
            fig.colorbar(image, ax=ax, fraction=0.04)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{exp.description}: control inputs (blank: CAV not on the road)")
    _save(fig, path)


def _rate_with_ci(row: dict[str, Any], name: str) -> tuple[float, float, float]:
    if row[name] is None:
        return np.nan, 0.0, 0.0
    return row[name], row[name] - row[name + "_ci_low"], row[name + "_ci_high"] - row[name]


def sweep_bars(exp: Experiment, rows: dict[tuple[str, str], dict[str, Any]],
               planners: list[str], path: Path) -> None:
    """Collision and PET violation rate per variant and planner, 95% Wilson intervals."""
    plt = _plt()
    variants = [v.name for v in exp.variants]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / max(1, len(planners))
    for ax, (name, label) in zip(axes, (("collision_rate", "collision rate"),
                                        ("pet_violation_rate", "PET violation rate")), strict=True):
        paper_label = "paper"
        for k, planner in enumerate(planners):
            stats = [_rate_with_ci(rows[(planner, v)], name) for v in variants]
            x = np.arange(len(variants)) + (k - (len(planners) - 1) / 2) * width
            bars = ax.bar(x, [s[0] for s in stats], width, label=planner,
                          yerr=np.array([[s[1] for s in stats], [s[2] for s in stats]]),
                          capsize=3)
            # A dot on each bar, so that a zero rate is visible too.
            ax.plot(x, [s[0] for s in stats], "o", ms=3, clip_on=False,
                    color=bars.patches[0].get_facecolor())
            paper = [rows[(planner, v)]["paper_" + name] for v in variants]
            if any(p is not None for p in paper):
                ax.scatter(x, [np.nan if p is None else p for p in paper], color="k",
                           marker="D", s=18, zorder=3, label=paper_label)
                paper_label = None
        ax.set_xticks(np.arange(len(variants)), variants, fontsize=8)
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
    handles, labels = axes[0].get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    axes[1].legend(unique.values(), unique.keys(), fontsize=7)
    fig.suptitle(f"{exp.description} (95% Wilson intervals; ◆ paper)")
    _save(fig, path)


def pet_vs_penetration(exp: Experiment, rows: dict[tuple[str, str], dict[str, Any]],
                       planners: list[str], path: Path) -> None:
    """PET violation rate against the CAV share per planner, 95% Wilson intervals."""
    plt = _plt()
    x = np.array([v.value for v in exp.variants], dtype=float)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for k, planner in enumerate(planners):
        stats = np.array([_rate_with_ci(rows[(planner, v.name)], "pet_violation_rate")
                          for v in exp.variants])
        shift = 0.008 * (k - (len(planners) - 1) / 2)  # planners side by side
        ax.errorbar(x + shift, stats[:, 0], yerr=stats[:, 1:].T, marker="o", capsize=3,
                    label=planner)
        paper = [rows[(planner, v.name)]["paper_pet_violation_rate"] for v in exp.variants]
        if any(p is not None for p in paper):
            ax.scatter(x, [np.nan if p is None else p for p in paper], color="k", marker="D",
                       zorder=3, label=f"paper ({planner})")
    ax.set_xticks(x, [f"{v.name}\n{100 * v.value:.0f}%" for v in exp.variants], fontsize=8)
    ax.set_xlabel("CAVs / vehicles")
    ax.set_ylabel("PET violation rate (PET < 1 s)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    ax.set_title("PET violations vs CAV penetration (95% Wilson intervals)", fontsize=9)
    _save(fig, path)


def latency_vs_n(exp: Experiment, latency: dict[tuple[str, str], dict[str, Any]],
                 planners: list[str], path: Path) -> None:
    """Median (solid) and p95 (dashed) decision latency against the number of CAVs."""
    plt = _plt()
    x = [v.value for v in exp.variants]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for planner in planners:
        med = [latency[(planner, v.name)]["decision_latency_median_ms"] for v in exp.variants]
        p95 = [latency[(planner, v.name)]["decision_latency_p95_ms"] for v in exp.variants]
        line = ax.plot(x, [np.nan if m is None else m for m in med], marker="o",
                       label=f"{planner} median")[0]
        ax.plot(x, [np.nan if p is None else p for p in p95], ls="--", color=line.get_color(),
                label=f"{planner} p95")
    ax.set_yscale("log")
    ax.set_xlabel("number of CAVs N (no HDV)")
    ax.set_ylabel("decision latency [ms]")
    ax.legend(fontsize=7)
    ax.set_title("Decision latency vs N (wall clock, this machine)", fontsize=9)
    _save(fig, path)


def draw_all(out_dir: Path, jobs: Sequence[Job], store: Store) -> list[Path]:
    """Every figure the run's experiments call for, in ``out_dir / "figures"``."""
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    by_cell = cells(jobs)
    planners = list(dict.fromkeys(j.planner for j in jobs))
    written: list[Path] = []
    for name in dict.fromkeys(j.experiment for j in jobs):
        present = {j.variant for j in jobs if j.experiment == name}  # all, or --variants
        exp = dataclasses.replace(EXPERIMENTS[name], variants=tuple(
            v for v in EXPERIMENTS[name].variants if v.name in present))
        exp_cells = {c: js for c, js in by_cell.items() if c[1] == name}
        if not exp.is_sweep:
            by_planner = {p: _ok(exp_cells[(p, name, exp.variants[0].name)], store)
                          for p in planners}
            paths = [fig_dir / f"{stem}_{name}.png"
                     for stem in ("velocity", "deviation", "pet", "controls")]
            velocity_profiles(exp, by_planner, store, paths[0])
            deviation_bars(exp, by_planner, paths[1])
            pet_distributions(exp, by_planner, store, paths[2])
            control_heatmaps(exp, by_planner, store, paths[3])
            written += paths
            continue
        rows = {(c[0], c[2]): summary_row(c, cell_records(js, store.records))
                for c, js in exp_cells.items()}
        if name == "scaling":
            latency = {(c[0], c[2]): latency_row(c, cell_records(js, store.records), store)
                       for c, js in exp_cells.items()}
            path = fig_dir / "latency_vs_n.png"
            latency_vs_n(exp, latency, planners, path)
        elif name == "penetration":
            path = fig_dir / "pet_vs_penetration.png"
            pet_vs_penetration(exp, rows, planners, path)
        else:
            path = fig_dir / f"{name}.png"
            sweep_bars(exp, rows, planners, path)
        written.append(path)
    return written


def capacity_figure(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Entry flow against circulating flow, total and per lane, with the HCM curves.

    Args:
        rows: ``scripts/capacity.py`` rows: ``point`` (``"one_arm"`` or ``"all_arms"``),
            ``conflict_flow`` [veh/h] and the results of
            :func:`~roundabout_bench.capacity.measure_capacity`, one row per seed.
        path: PNG to write.

    Returns:
        ``path``. Each seed is a small marker, the mean per conflicting flow a line; the
        all-arms-saturated point (mean over seeds) a star; HCM 2010 (Eqs. 21-4, 21-5) solid,
        the 15% band around its total shaded, HCM 6th edition dashed.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    v = np.linspace(0.0, 1400.0, 200)
    h10 = np.array([hcm2010_two_lane(x) for x in v])
    h6 = np.array([hcm6_two_lane(x) for x in v])
    colors = {"entry_total": "black", "entry_left": "tab:blue", "entry_right": "tab:orange"}
    labels = {"entry_total": "total", "entry_left": "left lane", "entry_right": "right lane"}
    hcm = {"entry_total": h10.sum(axis=1), "entry_left": h10[:, 0], "entry_right": h10[:, 1]}
    hcm6 = {"entry_total": h6.sum(axis=1), "entry_left": h6[:, 0], "entry_right": h6[:, 1]}
    ax.fill_between(v, 0.85 * hcm["entry_total"], 1.15 * hcm["entry_total"], color="0.9",
                    label="HCM 2010 total +-15%")
    one = [r for r in rows if r["point"] == "one_arm"]
    flows = sorted({float(r["conflict_flow"]) for r in one})
    for key, color in colors.items():
        ax.plot(v, hcm[key], color=color, lw=1.0, alpha=0.6)
        ax.plot(v, hcm6[key], color=color, lw=1.0, ls="--", alpha=0.4)
        ax.scatter([float(r["circulating"]) for r in one], [float(r[key]) for r in one],
                   s=8, color=color, alpha=0.4)
        means = [(np.mean([float(r["circulating"]) for r in one
                           if float(r["conflict_flow"]) == q]),
                  np.mean([float(r[key]) for r in one if float(r["conflict_flow"]) == q]))
                 for q in flows]
        if means:
            ax.plot(*zip(*means, strict=True), color=color, marker="o", lw=2,
                    label=f"simulated, {labels[key]}")
        sat = [r for r in rows if r["point"] == "all_arms"]
        if sat:
            ax.scatter([np.mean([float(r["circulating"]) for r in sat])],
                       [np.mean([float(r[key]) for r in sat])], marker="*", s=160,
                       color=color, edgecolor="white", zorder=5)
    ax.plot([], [], color="0.3", lw=1.0, label="HCM 2010 (Eqs. 21-4, 21-5)")
    ax.plot([], [], color="0.3", lw=1.0, ls="--", label="HCM 6th ed. (reference)")
    ax.scatter([], [], marker="*", s=120, color="0.3", label="all four arms saturated")
    ax.set_xlabel("circulating flow in front of the entry [veh/h]")
    ax.set_ylabel("entry flow [veh/h]")
    ax.set_xlim(0.0, 1400.0)
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Saturated two-lane entry: entry flow vs circulating flow")
    _save(fig, path)
    return path
