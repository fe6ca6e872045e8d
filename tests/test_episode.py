import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.idm import IdmPlanner
from roundabout_env.episode import episode_seed, run_episode
from roundabout_env.state import ACTIVE, EXITED

ROOT = Path(__file__).resolve().parents[1]


def test_run_episode_records_and_reproduces():
    a = run_episode("case2", IdmPlanner(), seed=5)
    b = run_episode("case2", IdmPlanner(), seed=5)
    assert np.array_equal(a.log.x, b.log.x) and a.metrics == b.metrics
    log = a.log
    assert log.n_vehicles == 8 and log.n_steps == a.steps + 1
    assert np.allclose(np.diff(log.t), 0.2)
    assert len(a.decision_times) == a.steps
    # Every CAV is done when the episode ends; the IDM reference leaves at its exit.
    cav = log.is_cav == 1
    assert not np.any(log.status[-1, cav] == ACTIVE)
    assert a.metrics["n_cavs"] == 4 and a.metrics["cav_exit_share"] == 1.0
    json.dumps(a.metrics)


def test_hdv_only_runs_through_the_core():
    r = run_episode("hdv_only", seed=1)
    assert r.metrics["n_cavs"] == 0
    assert np.all(r.log.status[-1] == EXITED)


def test_policy_required_with_cavs():
    with pytest.raises(ValueError, match="needs a policy"):
        run_episode("case1", None, seed=0)


def test_episode_seeds_are_distinct_and_stable():
    seeds = [episode_seed(0, i) for i in range(100)]
    assert len(set(seeds)) == 100 and seeds == [episode_seed(0, i) for i in range(100)]


def test_continuous_idm_matches_its_lane():
    r = run_episode("case1", IdmPlanner(), seed=2, action_type="continuous")
    assert r.metrics["cav_collision"] is False
    assert r.metrics["cav_exit_share"] == 1.0


def test_simulate_rejects_a_model_for_a_planner_without_one():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--planner",
                           "idm", "--model", "x", "--episodes", "1"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "takes no --model" in proc.stderr


def test_simulate_script_writes_summary_gif_and_jsonl(tmp_path):
    pytest.importorskip("pygame")
    gif, out, summ = tmp_path / "c.gif", tmp_path / "eps.jsonl", tmp_path / "summary.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--scenario",
                           "case1", "--episodes", "2", "--seed", "3", "--gif", str(gif),
                           "--out", str(out), "--summary", str(summ)],
                          capture_output=True, text=True, check=True, cwd=ROOT,
                          env={**os.environ, "SDL_VIDEODRIVER": "dummy"})
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["episodes"] == 2 and summary["scenario"] == "case1"
    assert set(summary) >= {"collision_rate", "pet_violation_rate", "exit_share", "avg_speed",
                            "mean_deviation"}
    assert gif.stat().st_size > 0
    assert json.loads(summ.read_text()) == summary
    lines = out.read_text().splitlines()
    assert [json.loads(x)["episode"] for x in lines] == [0, 1]


def test_run_episode_builds_one_params_and_one_geometry(monkeypatch):
    import roundabout_env.episode as episode
    import roundabout_env.geometry as geometry
    from roundabout_env.env import RoundaboutParallelEnv

    made, built, envs = [], [], []
    real_make, real_build = episode.make_params, geometry.build_geometry
    real_from_params = RoundaboutParallelEnv.from_params.__func__

    def recording_make(*args, **kw):
        made.append(real_make(*args, **kw))
        return made[-1]

    def counting_build(road):
        built.append(road)
        return real_build(road)

    def recording_from_params(cls, params, **kw):
        envs.append(real_from_params(cls, params, **kw))
        return envs[-1]

    monkeypatch.setattr(episode, "make_params", recording_make)
    monkeypatch.setattr(geometry, "build_geometry", counting_build)
    monkeypatch.setattr(RoundaboutParallelEnv, "from_params", classmethod(recording_from_params))
    result = run_episode("case1", IdmPlanner(), seed=3, time_limit=4.0)
    assert len(made) == 1 and len(envs) == 1 and envs[0].params is made[0]
    assert len(built) == 1
    assert made[0].scenario.time_limit == 4.0 and result.log.t[-1] <= 4.0 + 1e-9
