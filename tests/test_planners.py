import numpy as np
import pytest

import planners
import roundabout_env
from baselines.idm import IdmPlanner
from roundabout_env.actions import discrete_action
from roundabout_env.dynamics import update_pose
from roundabout_env.state import F_S, F_V, I_ARM_IN, I_LANE, I_STAGE


def test_registry():
    assert "idm" in planners.names()
    p = planners.make("idm")
    assert isinstance(p, IdmPlanner) and isinstance(p, planners.Planner)
    with pytest.raises(ValueError, match=r"unknown planner 'mcts-d99'.*idm"):
        planners.make("mcts-d99")
    with pytest.raises(ValueError, match="already registered"):
        planners.register("idm", IdmPlanner)


@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_idm_planner_valid_actions_for_every_live_agent(action_type):
    env = roundabout_env.parallel_env("case2", action_type=action_type)
    obs, _ = env.reset(seed=1)
    p = planners.make("idm")
    p.reset(1)
    for _ in range(30):
        actions = p.act(obs, env.snapshot())
        assert set(actions) == set(env.agents)
        for a, action in actions.items():
            assert env.action_space(a).contains(
                np.asarray(action, dtype=np.float32) if action_type == "continuous" else action)
        assert p.last_stats["wall_time_s"] >= 0.0
        obs, *_ = env.step(actions)
        if not env.agents:
            break


def test_idm_planner_brakes_behind_a_stopped_leader():
    env = roundabout_env.parallel_env("case1", start_dist_min=8.0, start_dist_max=8.0)
    obs, _ = env.reset(seed=0)
    world = env.world.copy()
    # Replace cav_1's vehicle by a stopped car 6 m ahead of cav_0 in cav_0's lane.
    s0 = env.snapshot().slot("cav_0")
    s1 = env.snapshot().slot("cav_1")
    for row in (I_ARM_IN, I_LANE, I_STAGE):
        world.i[row, s1] = world.i[row, s0]
    world.f[F_S, s1] = world.f[F_S, s0] + 6.0
    world.f[F_V, s1] = 0.0
    update_pose(world.f, world.i, env.params.geometry.seg, s1)
    snap = roundabout_env.Snapshot(world.frozen(), env.params, tuple(env.agents),
                                   env.snapshot().agent_slots, "discrete")
    assert IdmPlanner().act(obs, snap)["cav_0"] == discrete_action(0, 0)  # brake, keep lane
