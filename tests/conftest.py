import numpy as np
import pytest
from hypothesis import settings

import roundabout_env
from roundabout_env.actions import fill_controls
from roundabout_env.dynamics import Controls, step, update_pose
from roundabout_env.geometry import ENTRY_LINE, EXIT_LINE, RING, SEG_LEN, seg_id
from roundabout_env.routes import ring_exit_arc_length
from roundabout_env.scenarios import make_params
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    DRIVER_NORMAL,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_RING_EXIT_S,
    F_S,
    F_V,
    F_V0,
    I_AGENT,
    I_ARM_IN,
    I_ARM_OUT,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    WorldState,
)

# numba compiles on first call: a per-example deadline would only measure that.
settings.register_profile("project", deadline=None)
settings.load_profile("project")


@pytest.fixture
def params():
    return make_params("case2", noise_model="none")


def place(st: WorldState, v: int, params, *, stage: int, arm_in: int, arm_out: int, lane: int,
          s: float, speed: float, is_cav: bool, e: float = 0.0, agent: int = -1,
          crit_gap: float = 3.0, headway: float = 1.5, reaction: float = 0.0,
          traits: int = 0) -> None:
    """Put vehicle slot ``v`` at a hand-chosen place of the lane graph.

    An HDV is of the normal type with the given time headway [s], reaction time [s] and
    failure-mode bits (``TRAIT_*``).
    """
    geo = params.geometry
    st.i[I_STAGE, v] = stage
    st.i[I_ARM_IN, v] = arm_in
    st.i[I_ARM_OUT, v] = arm_out
    st.i[I_LANE, v] = lane
    st.i[I_PLAN_LANE, v] = lane
    st.i[I_IS_CAV, v] = int(is_cav)
    st.i[I_STATUS, v] = ACTIVE
    st.i[I_AGENT, v] = agent
    st.f[F_S, v] = s
    st.f[1, v] = e
    st.f[F_V, v] = speed
    st.f[F_V0, v] = 6.5
    st.f[F_CRIT_GAP, v] = crit_gap
    st.f[F_HEADWAY, v] = headway
    st.f[F_REACTION, v] = reaction
    st.i[I_TRAITS, v] = traits
    st.i[I_DRIVER_TYPE, v] = -1 if is_cav else DRIVER_NORMAL
    if stage == RING:
        theta = s / geo.ring_radius[lane]
        st.f[F_RING_EXIT_S, v] = ring_exit_arc_length(theta, geo.ring_radius[lane],
                                                      geo.diverge_theta[arm_out, lane])
    update_pose(st.f, st.i, geo.seg, v)


def place_oncoming_pair(st: WorldState, params, s_entry: float = 30.0) -> None:
    """A CAV (slot 0, agent 0) at 3 m/s on arm 0's left entry line, ``s_entry`` [m] along
    it, and an HDV (slot 1) leaving at 5 m/s abreast of it on arm 0's left exit line: their
    centre lines 4 m apart, opposite ways."""
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=3, lane=0, s=s_entry, speed=3.0,
          is_cav=True, agent=0)
    s_exit = params.geometry.seg[seg_id(EXIT_LINE, 0, 0), SEG_LEN] - s_entry
    place(st, 1, params, stage=EXIT_LINE, arm_in=2, arm_out=0, lane=0, s=s_exit, speed=5.0,
          is_cav=False)


__all__ = ["np", "place", "place_oncoming_pair", "seg_id"]


def run_planner_steps(planner, action_type="discrete", steps=25, seed=2):
    """Drive a Case 2 env with ``planner`` for up to ``steps`` steps; its actions, checked."""
    env = roundabout_env.parallel_env("case2", action_type=action_type)
    obs, _ = env.reset(seed=seed)
    planner.reset(seed)
    taken = []
    for _ in range(steps):
        actions = planner.act(obs, env.snapshot())
        assert set(actions) == set(env.agents)
        for a, action in actions.items():
            assert env.action_space(a).contains(action)
        taken.append(actions)
        obs, *_ = env.step(actions)
        if not env.agents:
            break
    return taken


def collides_when_held(state: WorldState, params, action: int, steps: int) -> bool:
    """Whether the vehicle in slot 0 collides within ``steps`` steps holding discrete
    ``action`` (the world's own HDVs, noise from a fixed seed)."""
    rng = np.random.default_rng(0)
    for _ in range(steps):
        controls = Controls.idle(state.n)
        fill_controls(controls, 0, action, "discrete", params)
        state = step(state, controls, params, rng)
        if state.i[I_STATUS, 0] == COLLIDED:
            return True
    return False
