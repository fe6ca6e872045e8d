"""End-to-end tests of scripts/benchmark.py on tiny suites (idm and fake planners)."""

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from roundabout_bench.experiments import STRESS_FLOWS

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
SCRIPT = ROOT / "scripts" / "benchmark.py"
FAKE = "benchmark_fakes:KeepSpeed"
SHORT = ["--override", "time_limit=8"]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(TESTS)])}
"""Environment of the script's subprocesses: the fakes importable."""


def _main():
    import importlib.util

    spec = importlib.util.spec_from_file_location("benchmark_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def run(out, *args, workers=1):
    code = _main()(["--out", str(out), "--workers", str(workers), "--no-progress", *args])
    assert code == 0


def records(out):
    lines = (Path(out) / "episodes.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines]


def comparable(record):
    """A record without its wall-clock part."""
    return {k: v for k, v in record.items() if k != "timing"}


def summary(out):
    with (Path(out) / "summary.csv").open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Every experiment, idm and a fake planner, 2 episodes, on the local pool."""
    out = tmp_path_factory.mktemp("tiny")
    args = ["--planners", f"idm,{FAKE}", "--experiments",
            "case1,case2,penetration,ablation-dmin,ablation-reward,ablation-uncertainty,"
            "scaling,demand", "--episodes", "2", *SHORT]
    start = time.perf_counter()
    run(out, *args, workers=2)
    return out, args, time.perf_counter() - start


def test_tiny_suite_writes_every_output(tiny):
    out, _, _ = tiny
    recs = records(out)
    # 28 cells (1 + 1 + 6 + 3 + 3 + 3 + 8 + 3) x 2 planners x 2 episodes, each once.
    assert len(recs) == 112 and len({r["key"] for r in recs}) == 112
    assert all(r["error"] is None for r in recs)
    for r in recs:
        assert (out / r["series"]).exists()
        assert r["metrics"]["n_cavs"] == len(r["metrics"]["per_cav"]) > 0
        assert r["cav_speed"]["n"] > 0 and r["decisions"] == len(
            np.load(out / r["series"])["decision_times"])
    rows = summary(out)
    assert len(rows) == 56 and all(row["episodes"] == "2" and row["errors"] == "0"
                                   for row in rows)
    # Two tables (the main figures, then safety margins and efficiency), 28 rows each.
    assert (out / "summary.md").read_text().count("\n| idm |") == 56
    assert "min TTC s (median)" in (out / "summary.md").read_text()
    latency = (out / "latency.csv").read_text().splitlines()
    assert len(latency) == 57 and "decision_latency_median_ms" in latency[0]
    figures = {p.name for p in (out / "figures").iterdir()}
    expected = {f"{stem}_{exp}.png" for stem in ("velocity", "deviation", "pet", "controls")
                for exp in ("case1", "case2")}
    expected |= {"pet_vs_penetration.png", "ablation-dmin.png", "ablation-reward.png",
                 "ablation-uncertainty.png", "demand.png", "latency_vs_n.png",
                 "idm_case2_ep0.gif", "benchmark_fakes_KeepSpeed_case2_ep0.gif"}
    assert figures == expected
    assert all((out / "figures" / f).stat().st_size > 1000 for f in figures)


def test_cav_free_flow_time_is_the_driven_distance_at_v_des():
    import planners
    from roundabout_env.episode import run_episode

    result = run_episode("case2", planners.make("idm"), 0)
    cavs = result.metrics["per_cav"]
    exited = [c for c in cavs if c["exited"]]
    assert exited and all(c["path_length"] > 10.0 for c in cavs)
    assert result.metrics["n_exited"] >= len(exited)
    for c in exited:
        assert c["free_flow_time"] == pytest.approx(c["path_length"] / 6.0)
        assert c["travel_time"] > 0.5 * c["free_flow_time"]
    assert all(c["free_flow_time"] is None for c in cavs if not c["exited"])


def test_stress_suite_runs_its_cells_at_two_episode_counts(tmp_path):
    run(tmp_path, "--suite", "stress", "--planners", f"idm,{FAKE}", "--episodes", "2",
        "--demand-episodes", "1", *SHORT, "--no-figures", "--no-gif")
    recs = records(tmp_path)
    demand = [r for r in recs if r["experiment"] == "stress-demand"]
    # 13 Case 2 cells (4 + 3 + 4 + 2) x 2 planners x 2 episodes, 2 demand cells x 2 x 1.
    assert len(recs) == 56 and len(demand) == 4
    assert {r["episode"] for r in demand} == {0}
    assert {r["overrides"]["flow"] for r in demand} == set(STRESS_FLOWS)
    assert {r["experiment"] for r in recs} == {"stress-forced", "stress-aggressive",
                                               "stress-reaction", "information",
                                               "stress-demand"}
    assert {tuple(r["overrides"]["type_shares"]) for r in recs
            if r["experiment"] == "stress-aggressive"} == {(0.2, 0.6, 0.2), (0.1, 0.5, 0.4),
                                                           (0.0, 0.4, 0.6)}
    rows = summary(tmp_path)
    assert len(rows) == 30
    assert {row["episodes"] for row in rows if row["experiment"] == "stress-demand"} == {"1"}
    assert {row["episodes"] for row in rows if row["experiment"] != "stress-demand"} == {"2"}
    assert all(row["throughput_veh_h"] and row["min_ttc_median"] for row in rows)


def test_chosen_variants_run_alone_and_draw_their_figures(tmp_path):
    run(tmp_path, "--experiments", "stress-forced,stress-reaction", "--variants",
        "forced=0,forced=0.1,delay=1.5", "--planners", "idm", "--episodes", "1", *SHORT,
        "--no-gif")
    assert {(r["experiment"], r["variant"]) for r in records(tmp_path)} == {
        ("stress-forced", "forced=0"), ("stress-forced", "forced=0.1"),
        ("stress-reaction", "delay=1.5")}
    assert len(summary(tmp_path)) == 3
    assert (tmp_path / "figures" / "stress-forced.png").is_file()
    assert (tmp_path / "figures" / "velocity_stress-reaction.png").is_file()  # one cell
    with pytest.raises(SystemExit):
        _main()(["--out", str(tmp_path), "--experiments", "case2", "--variants", "forced=0"])


def test_stress_suite_defaults_and_exclusive_experiments(tmp_path, capsys):
    main = _main()
    assert main(["--out", str(tmp_path), "--suite", "stress", "--report-only", "--no-figures",
                 "--no-progress"]) == 0
    rows = summary(tmp_path)
    from roundabout_bench import budget
    from roundabout_bench.experiments import STRESS_PLANNERS
    assert [row["planner"] for row in rows[:len(STRESS_PLANNERS)]] == list(STRESS_PLANNERS)
    assert len(rows) == 15 * len(STRESS_PLANNERS)
    err = capsys.readouterr().err
    assert (f"{budget.STRESS_EPISODES}, demand cells {budget.STRESS_DEMAND_EPISODES}"
            in err)
    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path), "--suite", "stress", "--experiments", "case2"])


def test_seeds_are_shared_and_variants_applied(tiny):
    out, _, _ = tiny
    recs = records(out)
    seeds = {(r["episode"], r["seed"]) for r in recs}
    assert len(seeds) == 2  # one seed per episode index, whatever the planner or cell
    pen = [r for r in recs if r["experiment"] == "penetration" and r["variant"] == "3/7"]
    assert all(r["metrics"]["n_vehicles"] == 7 and r["metrics"]["n_cavs"] == 3 for r in pen)
    dmin = [r for r in recs if r["experiment"] == "ablation-dmin"]
    assert {r["overrides"]["d_min"] for r in dmin} == {1.0, 2.0, 3.0}
    assert all(r["overrides"]["time_limit"] == 8 for r in recs)


def test_summary_matches_records(tiny):
    out, _, _ = tiny
    recs = [r for r in records(out) if r["planner"] == FAKE and r["experiment"] == "case2"]
    row = next(r for r in summary(out) if r["planner"] == FAKE and r["experiment"] == "case2")
    collided = sum(r["metrics"]["cav_collision"] for r in recs)
    assert float(row["collision_rate"]) == collided / 2
    speeds = np.concatenate([np.load(out / r["series"])["v"].ravel() for r in recs])
    speeds = speeds[np.isfinite(speeds)]
    assert float(row["avg_speed_mean"]) == pytest.approx(speeds.mean(), rel=1e-5)
    assert float(row["avg_speed_std"]) == pytest.approx(speeds.std(ddof=1), rel=1e-4)


def test_same_command_twice_same_summary(tiny, tmp_path):
    out, args, _ = tiny
    before = (out / "summary.csv").read_bytes()
    run(out, *args, "--no-figures", "--no-gif")  # rerun: everything is done already
    assert len(records(out)) == 112
    assert (out / "summary.csv").read_bytes() == before
    subset = ["--planners", f"idm,{FAKE}", "--experiments", "case2,ablation-dmin",
              "--episodes", "2", *SHORT, "--no-figures", "--no-gif"]
    run(tmp_path / "a", *subset, workers=2)
    run(tmp_path / "b", *subset)
    assert (tmp_path / "a" / "summary.csv").read_bytes() == \
        (tmp_path / "b" / "summary.csv").read_bytes()


def test_raising_and_missing_planners_yield_error_records(tmp_path):
    run(tmp_path, "--planners", "idm,benchmark_fakes:RaiseOnSecond,no_such_module:Planner",
        "--experiments", "case1", "--episodes", "2", *SHORT, "--no-figures", "--no-gif")
    recs = {(r["planner"], r["episode"]): r for r in records(tmp_path)}
    assert len(recs) == 6
    failed = recs[("benchmark_fakes:RaiseOnSecond", 1)]["error"]
    assert failed["type"] == "RuntimeError" and "second episode" in failed["message"]
    assert "benchmark_fakes.py" in failed["traceback"]
    assert recs[("benchmark_fakes:RaiseOnSecond", 0)]["error"] is None
    assert all(recs[("idm", i)]["error"] is None for i in range(2))
    assert all(recs[("no_such_module:Planner", i)]["error"]["type"] == "ModuleNotFoundError"
               for i in range(2))
    rows = {r["planner"]: r for r in summary(tmp_path)}
    assert (rows["benchmark_fakes:RaiseOnSecond"]["episodes"],
            rows["benchmark_fakes:RaiseOnSecond"]["errors"]) == ("1", "1")
    assert rows["no_such_module:Planner"]["collision_rate"] == ""
    # --retry-errors runs exactly the failed episodes again, without duplicates.
    run(tmp_path, "--planners", "idm,benchmark_fakes:RaiseOnSecond,no_such_module:Planner",
        "--experiments", "case1", "--episodes", "2", *SHORT, "--no-figures", "--no-gif",
        "--retry-errors")
    again = records(tmp_path)
    assert len(again) == 6 and len({r["key"] for r in again}) == 6


def test_worker_crash_is_recorded_and_the_rest_completes(tmp_path):
    run(tmp_path, "--planners", "idm,benchmark_fakes:CrashOnSecond", "--experiments",
        "case1", "--episodes", "3", *SHORT, "--no-figures", "--no-gif", workers=2)
    recs = {(r["planner"], r["episode"]): r for r in records(tmp_path)}
    assert len(recs) == 6
    crashed = [k for k, r in recs.items() if r["error"] is not None]
    assert crashed == [("benchmark_fakes:CrashOnSecond", 1)]
    assert recs[crashed[0]]["error"]["type"] == "WorkerCrashedError"


def slow_run(episodes):
    """The command line of a run of Slow and idm on case1, for the kill and signal tests."""
    return [sys.executable, str(SCRIPT), "--planners", "benchmark_fakes:Slow,idm",
            "--experiments", "case1", "--episodes", str(episodes), "--override",
            "time_limit=8", "--no-progress", "--no-figures", "--no-gif"]


def start_in_own_group(args, **kwargs):
    """Start ``args`` as the leader of a new process group, its pool workers in it too."""
    return subprocess.Popen(args, env=ENV, start_new_session=True, stdout=subprocess.DEVNULL,
                            **kwargs)


def wait_for_records(proc, out, count):
    """Wait (120 s at most: numba may compile first) until ``count`` episodes are recorded."""
    path = Path(out) / "episodes.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.read_text().count("\n") >= count:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be stopped"


def live_group(pgid):
    """Pids of the processes of group ``pgid`` that are not zombies, read from /proc."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            state, _, group = stat.read_text().rsplit(")", 1)[1].split()[:3]
        except OSError:  # the process ended while we looked
            continue
        if int(group) == pgid and state != "Z":
            pids.append(int(stat.parent.name))
    return pids


def test_kill_and_rerun_loses_and_duplicates_nothing(tmp_path):
    args = slow_run(4)
    killed = tmp_path / "killed"
    proc = start_in_own_group([*args, "--workers", "2", "--out", str(killed)],
                              stderr=subprocess.DEVNULL)
    path = killed / "episodes.jsonl"
    wait_for_records(proc, killed, 2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = path.read_text().count("\n")
    assert 2 <= done < 8
    with path.open("a") as fh:  # as if killed in the middle of writing a line
        fh.write('{"key": "benchmark_fakes:Slow/case1/default/S0/ep3", "pla')
    subprocess.run([*args, "--workers", "2", "--out", str(killed)], env=ENV, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    clean = tmp_path / "clean"
    subprocess.run([*args, "--workers", "1", "--out", str(clean)], env=ENV, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    got = records(killed)
    assert len(got) == 8 and len({r["key"] for r in got}) == 8
    want = {r["key"]: comparable(r) for r in records(clean)}
    assert {r["key"]: comparable(r) for r in got} == want
    assert (killed / "summary.csv").read_bytes() == (clean / "summary.csv").read_bytes()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
@pytest.mark.parametrize(("signum", "to_group", "status"),
                         [(signal.SIGTERM, False, 143), (signal.SIGINT, True, 130),
                          (signal.SIGKILL, False, -signal.SIGKILL)],
                         ids=["sigterm-to-parent", "ctrl-c-to-group", "sigkill-to-parent"])
def test_signal_stops_every_process_and_rerun_completes(tmp_path, signum, to_group, status):
    out = tmp_path / "out"
    args = [*slow_run(6), "--workers", "2", "--out", str(out)]
    with (tmp_path / "stderr").open("w") as stderr:
        proc = start_in_own_group(args, stderr=stderr)
    try:
        wait_for_records(proc, out, 2)
        assert len(live_group(proc.pid)) >= 4  # the script, 2 workers, the resource tracker
        start = time.monotonic()
        (os.killpg if to_group else os.kill)(proc.pid, signum)
        assert proc.wait(timeout=20) == status
        while live_group(proc.pid) and time.monotonic() < start + 20:
            time.sleep(0.05)
        assert live_group(proc.pid) == [], "processes of the run outlived it by 20 s"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    if signum != signal.SIGKILL:
        name = signal.Signals(signum).name
        assert f"interrupted by {name}" in (tmp_path / "stderr").read_text()
    assert 2 <= (out / "episodes.jsonl").read_text().count("\n") < 12
    subprocess.run(args, env=ENV, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    got = records(out)
    assert len(got) == 12 and len({r["key"] for r in got}) == 12
    assert all(r["error"] is None for r in got)


@pytest.mark.slow
def test_ray_backend_gives_the_same_records(tmp_path):
    pytest.importorskip("ray")
    args = ["--planners", f"idm,{FAKE}", "--experiments", "case1,case2", "--episodes", "2",
            *SHORT, "--no-figures", "--no-gif"]
    run(tmp_path / "local", *args, workers=2)
    run(tmp_path / "ray", *args, "--backend", "ray", workers=2)
    local = {r["key"]: r for r in records(tmp_path / "local")}
    ray = {r["key"]: r for r in records(tmp_path / "ray")}
    assert len(local) == 8
    assert {k: comparable(r) for k, r in ray.items()} == \
        {k: comparable(r) for k, r in local.items()}
    for key, r in local.items():
        a, b = np.load(tmp_path / "local" / r["series"]), np.load(tmp_path / "ray" /
                                                                 ray[key]["series"])
        assert set(a.files) == set(b.files)
        for name in a.files:
            if name != "decision_times":
                assert np.array_equal(a[name], b[name], equal_nan=True), (key, name)
    assert (tmp_path / "local" / "summary.csv").read_bytes() == \
        (tmp_path / "ray" / "summary.csv").read_bytes()
