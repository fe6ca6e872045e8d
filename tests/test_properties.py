"""Invariants over seeds and random action sequences (hypothesis)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import roundabout_env
from roundabout_env.dynamics import footprint_on_road
from roundabout_env.state import ACTIVE, F_PSI, F_V, F_X, F_Y, I_STATUS


def _check_world(env):
    w = env.world
    assert np.all(np.isfinite(w.f)), "NaN or inf in the state"
    active = w.i[I_STATUS] == ACTIVE
    v = w.f[F_V, active]
    assert np.all((v >= 0.0) & (v <= env.params.dynamics.v_max))
    geo, veh = env.params.geometry, env.params.vehicle
    corners = np.empty((4, 2))
    for k in np.flatnonzero(active):
        assert footprint_on_road(geo.drivable, geo.fillets, w.f[F_X, k], w.f[F_Y, k],
                                 w.f[F_PSI, k], veh.length, veh.width, corners)


@settings(max_examples=25)
@given(seed=st.integers(0, 2**31 - 1),
       scenario=st.sampled_from(["case1", "case2", "demand"]),
       action_type=st.sampled_from(["discrete", "continuous"]),
       action_seed=st.integers(0, 2**31 - 1))
def test_random_rollouts_keep_invariants(seed, scenario, action_type, action_seed):
    env = roundabout_env.parallel_env(scenario, action_type=action_type, time_limit=20.0)
    obs, _ = env.reset(seed=seed)
    for agent in env.possible_agents:
        env.action_space(agent).seed(action_seed)
    for _ in range(100):
        for agent, o in obs.items():
            assert np.all(np.isfinite(o))
            assert env.observation_space(agent).contains(o), agent
        _check_world(env)
        if not env.agents:
            break
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
