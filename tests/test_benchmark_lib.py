"""Unit tests of the benchmark package (roundabout_bench): statistics, store, jobs,
budget, experiments, paper values and summary rows."""

import argparse
import json
import math

import numpy as np
import pytest

from roundabout_bench import budget
from roundabout_bench.cli import parse_override
from roundabout_bench.experiments import (
    CAPACITY_PER_ARM,
    EXPERIMENTS,
    SUITES,
    experiment,
)
from roundabout_bench.jobs import make_jobs
from roundabout_bench.paper import PAPER, PAPER_COLUMNS, paper_values
from roundabout_bench.runner import Outcome
from roundabout_bench.stats import mean_band, pooled, wilson
from roundabout_bench.store import Store
from roundabout_bench.summary import markdown, summary_row
from roundabout_env.episode import episode_seed
from roundabout_env.scenarios import make_params


def test_wilson_known_values():
    low, high = wilson(0, 10)
    assert low == 0.0 and high == pytest.approx(3.8414588 / 13.8414588, rel=1e-6)
    low, high = wilson(5, 10)
    assert (low, high) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert wilson(10, 10) == (pytest.approx(1 - 3.8414588 / 13.8414588, rel=1e-6), 1.0)
    assert wilson(0, 0) == (None, None)
    with pytest.raises(ValueError, match="successes"):
        wilson(3, 2)


def test_pooled_moments_equal_concatenated_samples():
    rng = np.random.default_rng(1)
    parts = [rng.normal(5, 1, n) for n in (3, 10, 1)]
    moments = [{"n": p.size, "sum": p.sum(), "sum_sq": (p * p).sum()} for p in parts]
    mean, std = pooled(moments)
    allv = np.concatenate(parts)
    assert mean == pytest.approx(allv.mean()) and std == pytest.approx(allv.std(ddof=1))
    assert pooled([]) == (None, None)
    assert pooled([{"n": 1, "sum": 2.0, "sum_sq": 4.0}]) == (2.0, None)


def test_mean_band_ignores_nan():
    samples = np.array([[1.0, 2.0, np.nan], [3.0, np.nan, np.nan]])
    mean, low, high = mean_band(samples)
    assert mean[0] == 2.0 and mean[1] == 2.0 and np.isnan(mean[2])
    half = 1.959963984540054 * math.sqrt(2.0 / 2)  # sample var of (1, 3) is 2, n = 2
    assert high[0] - mean[0] == pytest.approx(half) and np.isnan(low[1])


def _outcome(key, error=False):
    record = {"key": key, "error": {"type": "X"} if error else None}
    series = None if error else {"t": np.arange(3, dtype=np.float32)}
    return Outcome(key, record, series)


def test_store_appends_and_repairs_a_truncated_last_line(tmp_path):
    store = Store(tmp_path)
    store.open()
    store.append(_outcome("a"))
    store.append(_outcome("b", error=True))
    with pytest.raises(ValueError, match="already recorded"):
        store.append(_outcome("a"))
    with store.path.open("a") as fh:
        fh.write('{"key": "c", "err')
    again = Store(tmp_path)
    assert set(again.open()) == {"a", "b"}
    assert store.path.read_text().endswith("\n") and store.path.read_text().count("\n") == 2
    assert np.array_equal(again.series(again.records["a"])["t"], np.arange(3))
    assert again.drop_errors() == 1 and set(Store(tmp_path).open()) == {"a"}


def test_store_rejects_corruption_and_duplicates(tmp_path):
    path = tmp_path / "episodes.jsonl"
    path.write_text('{"key": "a", "error": null}\nnot json\n{"key": "b", "error": null}\n')
    with pytest.raises(ValueError, match=r"episodes\.jsonl:2"):
        Store(tmp_path).open()
    path.write_text('{"key": "a", "error": null}\n{"key": "a", "error": null}\n')
    with pytest.raises(ValueError, match="recorded twice"):
        Store(tmp_path).open()


def test_jobs_share_seeds_and_have_unique_keys():
    jobs = make_jobs(["idm", "x:y"], ["case2", "ablation-dmin"], 3, 7, {"time_limit": 9})
    assert len(jobs) == 2 * 4 * 3 and len({j.key for j in jobs}) == len(jobs)
    assert all(j.seed == episode_seed(7, j.episode) for j in jobs)
    assert jobs[0].key == "idm/case2/default/S7/ep0/time_limit=9"
    assert [j.episode for j in jobs[:8]] == [0] * 8  # episode index outermost
    with pytest.raises(ValueError, match="clashes"):
        make_jobs(["idm"], ["ablation-dmin"], 1, 0, {"d_min": 1.5})
    with pytest.raises(ValueError, match="episodes"):
        make_jobs(["idm"], ["case1"], 0, 0)
    with pytest.raises(ValueError, match="unknown experiment"):
        experiment("case3")


def test_variant_names_choose_cells_and_keep_their_keys():
    every = make_jobs(["idm"], ["stress-forced", "stress-reaction"], 2, 0)
    some = make_jobs(["idm"], ["stress-forced", "stress-reaction"], 2, 0,
                     variant_names=["forced=0.1", "delay=1.5"])
    assert {j.variant for j in some} == {"forced=0.1", "delay=1.5"} and len(some) == 2 * 2
    assert {j.key for j in some} < {j.key for j in every}
    with pytest.raises(ValueError, match=r"'forced=0\.3'.*forced=0\.05"):
        make_jobs(["idm"], ["stress-forced"], 1, 0, variant_names=["forced=0.3"])
    with pytest.raises(ValueError, match=r"'case2' has none of the variants forced=0\.1"):
        make_jobs(["idm"], ["case2", "stress-forced"], 1, 0, variant_names=["forced=0.1"])


def test_every_variant_is_a_valid_config():
    for exp in EXPERIMENTS.values():
        for variant in exp.variants:
            make_params(exp.scenario, **variant.overrides)
    shares = [v.value for v in EXPERIMENTS["penetration"].variants]
    assert shares == pytest.approx([1 / 5, 2 / 6, 3 / 7, 4 / 7, 4 / 6, 1.0])
    assert [v.value for v in EXPERIMENTS["scaling"].variants] == list(range(1, 9))


def test_stress_experiments_set_the_hdv_failure_modes():
    def hdv(name, field):
        exp = EXPERIMENTS[name]
        return [getattr(make_params(exp.scenario, **v.overrides).hdv, field)
                for v in exp.variants]

    assert hdv("stress-forced", "forced_entry_share") == [0.0, 0.02, 0.05, 0.10]
    assert hdv("stress-aggressive", "type_shares") == [(0.2, 0.6, 0.2), (0.1, 0.5, 0.4),
                                                       (0.0, 0.4, 0.6)]
    assert [v.value for v in EXPERIMENTS["stress-aggressive"].variants] == [0.2, 0.4, 0.6]
    assert hdv("stress-reaction", "reaction_delay") == [0.0, 0.5, 1.0, 1.5]
    defaults = make_params("case2").hdv
    assert (defaults.forced_entry_share, defaults.type_shares, defaults.reaction_delay) == \
        (0.02, (0.2, 0.6, 0.2), 0.0)
    demand = EXPERIMENTS["stress-demand"]
    flows = [make_params(demand.scenario, **v.overrides).scenario.flow for v in demand.variants]
    assert flows == pytest.approx([0.6 * CAPACITY_PER_ARM,
                                   0.9 * CAPACITY_PER_ARM])
    assert demand.scenario == "demand" and all(
        EXPERIMENTS[e].scenario == "case2" for e in ("stress-forced", "stress-aggressive",
                                                     "stress-reaction", "information"))
    assert SUITES["stress"] == ("stress-forced", "stress-aggressive", "stress-reaction",
                                "information", "stress-demand")
    assert all(name in EXPERIMENTS for suite in SUITES.values() for name in suite)


def test_demand_cells_take_their_own_episode_count():
    jobs = make_jobs(["idm", "x:y"], ["stress-forced", "stress-demand"], 5, 0,
                     demand_episodes=2)
    per_cell = {}
    for job in jobs:
        per_cell[job.cell] = per_cell.get(job.cell, 0) + 1
    assert len(per_cell) == 2 * 6
    assert all(n == (2 if exp == "stress-demand" else 5) for (_, exp, _), n in
               per_cell.items())
    assert [j.episode for j in jobs[:12]] == [0] * 12  # episode index still outermost
    assert {j.seed for j in jobs if j.experiment == "stress-demand"} == \
        {episode_seed(0, 0), episode_seed(0, 1)}
    assert len(make_jobs(["idm"], ["case2", "demand"], 3, 0)) == 3 + 3 * 3
    with pytest.raises(ValueError, match="demand_episodes"):
        make_jobs(["idm"], ["demand"], 3, 0, demand_episodes=0)


def test_stress_budget_fits_about_an_hour():
    from roundabout_bench.experiments import STRESS_FLOWS, STRESS_PLANNERS

    hour = budget.stress_estimate(STRESS_PLANNERS, budget.STRESS_EPISODES,
                                  budget.STRESS_DEMAND_EPISODES)
    assert 0.75 * 3600 <= hour <= 1.1 * 3600
    # By hand: 13 Case 2 cells and the two demand flows, measured costs, 2 cores.
    case2 = sum(budget.CASE2_EPISODE_S[p] for p in STRESS_PLANNERS)
    demand = sum(budget.job_cost(p, "demand", q) for p in STRESS_PLANNERS
                 for q in STRESS_FLOWS)
    assert budget.stress_estimate(STRESS_PLANNERS, 10, 3) == pytest.approx(
        (13 * 10 * case2 + 3 * demand) / 2 + budget.FIXED_S)
    assert budget.job_cost("mcts-d8", "demand", 330.0) == \
        budget.DEMAND_EPISODE_S["mcts-d8"][0]
    (q0, q1), (c0, c1) = budget.DEMAND_FLOWS, budget.DEMAND_EPISODE_S["mcts-d8"]
    assert budget.job_cost("mcts-d8", "demand", q1 + 100.0) == pytest.approx(
        c1 + 100.0 * (c1 - c0) / (q1 - q0))  # extrapolated above the measured flows
    assert budget.job_cost("mcts-d8", "demand", q0 - 100.0) == c0  # held below them
    assert budget.job_cost("idm", "case1", None) == budget.CASE2_EPISODE_S["idm"]
    assert budget.job_cost("sac", "case1", None) == budget.episode_cost("sac")
    assert budget.job_cost("sac", "demand", 330.0) == pytest.approx(
        budget.DEMAND_EPISODE_S["mcts-d8"][0] * budget.episode_cost("sac")
        / budget.episode_cost("mcts-d8"))


def test_budget_arithmetic_and_default_fits():
    # 10 idm episodes: 10 * (190 * 0.0005 + 0.1) s on 2 cores, plus 60 s fixed.
    assert budget.estimate(["idm"], 1, 10, gifs=False) == pytest.approx(10 * 0.195 / 2 + 60)
    planners = ("mcts-d8", "mcts-d3", "mcts-baseline", "nash", "stackelberg", "ppo", "sac",
                "idm")
    n = budget.default_episodes(planners, 2)
    limit = budget.MARGIN * budget.BUDGET_S
    assert budget.estimate(planners, 2, n) <= limit < budget.estimate(planners, 2, n + 1)
    assert n >= 10


def test_paper_values_are_fractions_as_printed():
    assert paper_values("stackelberg", "case2", "default")["paper_collision_rate"] == 0.33
    assert paper_values("mcts-d8", "case2", "default")["paper_pet_violation_rate"] == 0.031
    assert paper_values("mcts-d8", "ablation-dmin", "d_min=1")["paper_pet_violation_rate"] \
        == 0.082
    assert paper_values("idm", "case1", "default") == dict.fromkeys(PAPER_COLUMNS)
    for (planner, exp, variant), row in PAPER.items():
        assert variant in {v.name for v in EXPERIMENTS[exp].variants}, (planner, exp, variant)
        assert all(0 <= row[c] <= 1 for c in row if "rate" in c)


def _record(collided, events, violations, speeds, per_cav_dist):
    return {"error": None, "metrics": {
        "cav_collision": collided, "pet_cav": {"events": events, "violations": violations},
        "collisions": {"C2C": int(collided), "C2H": 0, "H2H": 0},
        "per_cav": [{"min_distance": d, "exited": not collided, "travel_time": 20.0,
                     "min_ttc": None, "free_flow_time": None} for d in per_cav_dist],
        "duration": 30.0, "n_vehicles": 8, "n_exited": 8 - 2 * collided},
        "cav_speed": {"n": len(speeds), "sum": sum(speeds),
                      "sum_sq": sum(s * s for s in speeds)},
        "cav_deviation": {"n": 1, "sum": 0.5, "sum_sq": 0.25}}


def test_summary_row_by_hand():
    recs = [_record(True, 4, 1, [4.0, 6.0], [0.0, 3.0]),
            _record(False, 6, 0, [5.0], [2.0, None]),
            {"error": {"type": "RuntimeError"}, "metrics": None}]
    row = summary_row(("mcts-d8", "case2", "default"), recs)
    assert (row["episodes"], row["errors"]) == (2, 1)
    assert row["collision_rate"] == 0.5
    assert (row["collision_rate_ci_low"], row["collision_rate_ci_high"]) == wilson(1, 2)
    assert row["pet_violation_rate"] == 0.1 and row["pet_events"] == 10
    assert row["avg_speed_mean"] == 5.0 and row["avg_speed_std"] == pytest.approx(1.0)
    assert row["min_distance"] == 0.0 and row["min_distance_mean"] == 1.0
    assert row["cav_exited_share"] == 0.5 and row["collisions_c2c"] == 1
    assert row["trajectory_deviation_mean"] == 0.5 and row["trajectory_deviation_std"] == 0.0
    assert row["paper_collision_rate"] == 0.02
    assert row["exited_share"] == 14 / 16 and row["throughput_veh_h"] == 14 * 60
    assert row["min_ttc_median"] == math.inf and row["min_ttc_below_share"] == 0.0
    assert row["cav_delay_ratio_mean"] is None
    json.dumps(row)


def _stress_record(ttcs, cavs, duration, n_vehicles, n_exited):
    """A record with per-CAV ``min_ttc`` and ``(travel_time, free_flow_time)`` pairs."""
    per_cav = [{"min_distance": 1.0, "exited": t is not None, "travel_time": t,
                "free_flow_time": f, "min_ttc": ttc}
               for ttc, (t, f) in zip(ttcs, cavs, strict=True)]
    return {"error": None, "metrics": {
        "cav_collision": False, "pet_cav": {"events": 0, "violations": 0},
        "collisions": {"C2C": 0, "C2H": 0, "H2H": 0}, "per_cav": per_cav,
        "duration": duration, "n_vehicles": n_vehicles, "n_exited": n_exited},
        "cav_speed": {"n": 1, "sum": 5.0, "sum_sq": 25.0},
        "cav_deviation": {"n": 1, "sum": 0.5, "sum_sq": 0.25}}


def test_stress_columns_by_hand():
    recs = [_stress_record([0.8, 3.0], [(30.0, 20.0), (20.0, 20.0)], 60.0, 8, 6),
            _stress_record([2.0, None], [(None, None), (15.0, 10.0)], 40.0, 8, 7),
            _stress_record([None, None], [(12.0, 12.0), (18.0, 12.0)], 100.0, 4, 3)]
    row = summary_row(("idm", "stress-demand", "flow=330"), recs)
    # Episode minima 0.8, 2.0, inf: median 2.0, one of three below 1.5 s.
    assert row["min_ttc_median"] == 2.0
    assert row["min_ttc_below_share"] == pytest.approx(1 / 3)
    assert (row["min_ttc_below_share_ci_low"], row["min_ttc_below_share_ci_high"]) == \
        wilson(1, 3)
    # Exited CAVs: ratios 1.5, 1.0, 1.5, 1.0, 1.5; excess 10, 0, 5, 0, 6 s.
    assert row["cav_delay_ratio_mean"] == pytest.approx(6.5 / 5)
    assert row["cav_delay_mean"] == pytest.approx(21.0 / 5)
    # 16 vehicles exited in 200 s of simulated time; 16 of 20 that entered.
    assert row["throughput_veh_h"] == pytest.approx(16 * 3600 / 200)
    assert row["exited_share"] == pytest.approx(0.8)
    assert summary_row(("idm", "case2", "default"), recs[2:])["min_ttc_median"] == math.inf
    old = _stress_record([1.0], [(10.0, 10.0)], 10.0, 4, 0)
    del old["metrics"]["n_exited"]
    old["metrics"]["exit_share"] = 0.5
    assert summary_row(("idm", "case2", "default"), [old])["throughput_veh_h"] == 720.0
    lat = {"decision_latency_median_ms": 1.0, "decision_latency_p95_ms": 2.0}
    text = markdown([row], [lat], "cmd")
    assert "| idm | stress-demand | flow=330 | 0.0 [0.0, 56.1] | n/a | 2.00 | 33.3 [" in text
    assert "| 1.30 | 4.2 | 288 | 80.0 |" in text


def test_parse_override_reads_json_values_and_rejects_a_missing_key():
    assert parse_override("d_min=3") == ("d_min", 3)
    assert parse_override("noise_model=none") == ("noise_model", "none")
    assert parse_override("saturated_arms=[0, 1]") == ("saturated_arms", [0, 1])
    for bad in ("d_min", "=3"):
        with pytest.raises(argparse.ArgumentTypeError, match="KEY=VALUE"):
            parse_override(bad)
