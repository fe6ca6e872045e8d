"""RLlib multi-agent PPO (the ``rllib`` extra): the env wrapper, a short training run on a
local 2-runner Ray instance, and its checkpoint as a planner.

Skipped where ``ray[rllib]`` is not installed; the README's test command installs the extra
after the main suite and runs these (``-m rllib``).
"""

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib.algorithms.ppo", reason="needs the rllib extra")

import planners
from baselines.rllib_env import RoundaboutRllibEnv
from baselines.rllib_policy import RllibPolicy
from baselines.rllib_train import RllibConfig, module_path, train
from roundabout_env.episode import run_episode
from tests.test_boundary import (
    test_no_planner_can_tell_worlds_apart_that_differ_only_in_hidden_fields as boundary_check,
)

pytestmark = pytest.mark.rllib

TINY = RllibConfig(timesteps=600, num_env_runners=2, envs_per_runner=1, train_batch=300,
                   minibatch=128, epochs=1, hidden=(16,), checkpoint_every=1, seed=5)


def _rollout(env, seed, steps=30):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, rewards, terminated, truncated, _ = env.step({a: 7 for a in env.agents})
        out.append((obs, rewards))
        if terminated["__all__"] or truncated["__all__"]:
            break
    return out


def test_the_wrapper_passes_rllibs_env_check_and_covers_agents_that_enter_later():
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    env = RoundaboutRllibEnv({"scenarios": ["demand"]})
    check_multiagent_environments(env)
    obs, _ = env.reset(seed=0)
    assert len(obs) < len(env.possible_agents)  # demand: CAVs enter later
    assert set(env.observation_space.spaces) == set(env.possible_agents)
    assert set(env.action_space.spaces) == set(env.possible_agents)
    for _ in range(400):
        obs, *_ = env.step({a: 7 for a in env.agents})
        assert set(obs) <= set(env.possible_agents)
        assert env.agents == list(env.par_env.agents)


def test_scenarios_take_turns_and_a_seed_gives_the_same_episodes():
    a = RoundaboutRllibEnv({"scenarios": ["case1", "case2"]})
    b = RoundaboutRllibEnv({"scenarios": ["case1", "case2"]})
    seen = []
    for k in range(3):
        seed = 11 if k == 0 else None
        ra, rb = _rollout(a, seed), _rollout(b, seed)
        seen.append(a.scenario)
        for x, y in zip(ra[1:], rb[1:], strict=True):
            assert x[1] == y[1]
            for agent in x[0]:
                np.testing.assert_array_equal(x[0][agent], y[0][agent])
    assert seen == ["case1", "case2", "case1"]
    # the worker index picks the first scenario
    c = RoundaboutRllibEnv(_Context({"scenarios": ["case1", "case2"]}, worker_index=1))
    c.reset(seed=0)
    assert c.scenario == "case2"


class _Context(dict):
    """A stand-in for RLlib's ``EnvContext``: a dict with a ``worker_index``."""

    def __init__(self, config, worker_index):
        super().__init__(config)
        self.worker_index = worker_index


@pytest.mark.parametrize("config, match", [
    ({"scenarios": ["hdv_only"]}, "CAV-free"),
    ({"scenarios": ["nope"]}, "unknown"),
    ({"scenarios": []}, "empty"),
    ({"scenarios": ["case1", "penetration"]}, "different CAV sets"),
])
def test_bad_env_configs_are_rejected_naming_the_scenario(config, match):
    with pytest.raises(ValueError, match=match):
        RoundaboutRllibEnv(config)


@pytest.mark.parametrize("field, value", [("timesteps", 0), ("num_env_runners", -1),
                                          ("scenarios", ("hdv_only",)), ("hidden", ())])
def test_bad_training_configs_are_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        RllibConfig(**{field: value})


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib")
    return out, train(TINY, out, progress=False)


@pytest.mark.slow
def test_a_short_run_on_a_local_two_runner_ray_instance_writes_progress_and_checkpoint(
        trained):
    out, summary = trained
    lines = [json.loads(x) for x in (out / "progress.jsonl").read_text().splitlines()]
    assert [x["iteration"] for x in lines] == list(range(1, len(lines) + 1))
    assert lines[-1]["env_steps"] >= TINY.timesteps > lines[-2]["env_steps"]
    # every CAV acts at most once per env step, and there are 4 per world
    assert lines[-1]["env_steps"] <= lines[-1]["agent_steps"] <= 4 * lines[-1]["env_steps"]
    assert summary["num_env_runners"] == 2 and summary["agent_steps_per_s"] > 0
    assert json.loads((out / "summary.json").read_text()) == summary
    assert module_path(out).is_dir()


@pytest.mark.slow
def test_a_rerun_continues_from_the_checkpoint_and_refuses_another_config(trained, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(trained[0], out)
    before = (out / "progress.jsonl").read_text().splitlines()
    (out / "progress.jsonl").write_text("\n".join([*before, json.dumps(
        {"iteration": 99, "env_steps": 0, "agent_steps": 0})]) + "\n")  # after the checkpoint
    longer = dataclasses.replace(TINY, timesteps=TINY.timesteps + TINY.train_batch)
    summary = train(longer, out, progress=False)
    lines = [json.loads(x) for x in (out / "progress.jsonl").read_text().splitlines()]
    assert [x["iteration"] for x in lines] == list(range(1, len(before) + 2))
    assert lines[:-1] == [json.loads(x) for x in before]
    assert lines[-1]["env_steps"] == summary["env_steps"] >= longer.timesteps
    assert lines[-1]["env_steps"] - lines[-2]["env_steps"] == TINY.train_batch
    with pytest.raises(ValueError, match="another config"):
        train(dataclasses.replace(longer, lr=1e-3), out, progress=False)


@pytest.mark.slow
def test_the_checkpoint_acts_as_a_planner_deterministically(trained):
    out, _ = trained
    for where in (out, out / "checkpoint", module_path(out)):
        assert isinstance(planners.make("rllib", path=where), RllibPolicy)
    first = run_episode("case2", planners.make("rllib", path=out), seed=3)
    again = run_episode("case2", planners.make("rllib", path=out), seed=3)
    assert first.steps > 0 and first.metrics == again.metrics


@pytest.mark.slow
def test_the_rllib_planner_cannot_tell_worlds_apart_that_differ_only_in_hidden_fields(
        trained, monkeypatch):
    boundary_check(monkeypatch, "rllib", {"path": trained[0]})


@pytest.mark.slow
def test_simulate_runs_the_checkpoint(trained):
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, str(root / "scripts" / "simulate.py"), "--planner",
                           "rllib", "--model", str(trained[0]), "--episodes", "1",
                           "--scenario", "case1"],
                          capture_output=True, text=True, check=True, cwd=root)
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["planner"] == "rllib" and summary["episodes"] == 1


def _weights(run_dir):
    import pickle

    state = pickle.loads(next(module_path(run_dir).glob("module_state*")).read_bytes())
    return {k: np.asarray(v) for k, v in state.items()}


@pytest.mark.slow
def test_a_seed_reproduces_the_run_to_the_bit(tmp_path):
    """Two script runs with one seed (2 env runners each) give the same progress lines and
    the same network; the script fixes the hash seed RLlib's agent order depends on."""
    root = Path(__file__).resolve().parents[1]
    runs = []
    for name in ("a", "b"):
        subprocess.run([sys.executable, str(root / "scripts" / "train_rllib.py"),
                        "--timesteps", "600", "--train-batch", "300", "--minibatch", "128",
                        "--epochs", "1", "--hidden", "16", "--envs-per-runner", "1",
                        "--eval-episodes", "0", "--seed", "4", "--no-progress",
                        "--out", str(tmp_path / name)],
                       capture_output=True, text=True, check=True, cwd=root)
        lines = [json.loads(x) for x in (tmp_path / name / "progress.jsonl").read_text()
                 .splitlines()]
        runs.append(([{k: x[k] for k in ("env_steps", "agent_steps", "episode_return_mean")}
                      for x in lines], _weights(tmp_path / name)))
        assert json.loads((tmp_path / name / "summary.json").read_text())["reproducible"]
    assert runs[0][0] == runs[1][0]
    assert runs[0][1].keys() == runs[1][1].keys()
    for key, value in runs[0][1].items():
        np.testing.assert_array_equal(value, runs[1][1][key])


def test_rllib_without_a_path_or_with_a_wrong_one_says_what_it_needs(tmp_path):
    with pytest.raises(ValueError, match="needs path"):
        planners.make("rllib")
    with pytest.raises(ValueError, match="does not exist"):
        planners.make("rllib", path=tmp_path / "missing")
    with pytest.raises(ValueError, match="no RLlib policy"):
        planners.make("rllib", path=tmp_path)
