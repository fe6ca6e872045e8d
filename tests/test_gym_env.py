import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import roundabout_env
from roundabout_env.gym_env import RoundaboutGymEnv


@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_gymnasium_and_sb3_checks(action_type):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(roundabout_env.GYM_ID, action_type=action_type)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The continuous space is in physical units, (a [m/s^2], phi_dot [rad/s], delta), by
        # design; SB3 users can wrap it in gymnasium.wrappers.RescaleAction.
        warnings.filterwarnings("ignore", message=".*symmetric and normalized")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_checker.check_env(env.unwrapped, warn=True)


def test_episode_runs_and_reproduces():
    def rollout(seed):
        env = gym.make(roundabout_env.GYM_ID)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        total, frames = 0.0, [obs]
        for _ in range(400):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            total += r
            frames.append(obs)
            assert "action_mask" in info
            if term or trunc:
                break
        return total, np.stack(frames)

    a, b = rollout(3), rollout(3)
    assert a[0] == b[0] and np.array_equal(a[1], b[1])


def test_needs_exactly_one_cav():
    with pytest.raises(ValueError, match="exactly one CAV"):
        RoundaboutGymEnv("case2")
    env = RoundaboutGymEnv("case2", n_cav=1)
    assert env.parallel.possible_agents == ["cav_0"]
