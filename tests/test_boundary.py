import numpy as np
import pytest

import planners
import roundabout_env
from roundabout_env import transition
from roundabout_env.boundary import (
    guessed_exits,
    indicator_users,
    indicators,
    planner_view,
    population_means,
    sensed_state,
)
from roundabout_env.geometry import ENTRY_LINE, EXIT_ARC, RING
from roundabout_env.scenarios import make_params
from roundabout_env.state import (
    ACTIVE,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_RING_EXIT_S,
    F_SPAWN_TIME,
    F_V0,
    I_ARM_IN,
    I_ARM_OUT,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    WAITING,
)
from tests.conftest import place


def _perturb_hidden(world, rng, keep_exits_of=None):
    """A copy of ``world`` whose HDV drivers' internals (only those) are redrawn."""
    out = world.copy()
    hdv = np.flatnonzero(out.i[I_IS_CAV] == 0)
    out.f[F_V0, hdv] = rng.uniform(3.0, 12.0, hdv.size)
    out.f[F_CRIT_GAP, hdv] = rng.uniform(0.5, 6.0, hdv.size)
    out.f[F_HEADWAY, hdv] = rng.uniform(0.5, 3.0, hdv.size)
    out.f[F_REACTION, hdv] = rng.uniform(0.0, 3.0, hdv.size)
    out.i[I_DRIVER_TYPE, hdv] = rng.integers(0, 3, hdv.size)
    out.i[I_TRAITS, hdv] = rng.integers(0, 8, hdv.size)
    out.f[F_RING_EXIT_S, hdv] += rng.uniform(1.0, 50.0, hdv.size)
    out.i[I_PLAN_LANE, hdv] = 1 - out.i[I_PLAN_LANE, hdv]
    unseen = hdv[out.i[I_LC_RESULT, hdv] != 1]  # a granted change is seen; a wish is not
    out.i[I_LC_RESULT, unseen] = rng.choice([0, -1], unseen.size)
    not_exiting = hdv[out.i[I_STAGE, hdv] < EXIT_ARC]
    if keep_exits_of is None:
        out.i[I_ARM_OUT, not_exiting] = rng.integers(0, 4, not_exiting.size)
    waiting = hdv[out.i[I_STATUS, hdv] == WAITING]
    out.f[F_SPAWN_TIME, waiting] = rng.uniform(0.0, 100.0, waiting.size)
    out.i[I_ARM_IN, waiting] = rng.integers(0, 4, waiting.size)
    return out


@pytest.mark.parametrize("scenario", ["case2", "demand"])
def test_the_sensed_view_is_the_same_whatever_the_drivers_internals(scenario):
    params = make_params(scenario, indicator_reliability=0.0)
    env = roundabout_env.RoundaboutParallelEnv.from_params(params)
    env.reset(seed=5)
    idm = planners.make("idm")
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(60):
        if not env.agents:
            break
        world = env.world
        showing = np.zeros(world.n, dtype=bool)  # nobody indicates
        view = sensed_state(world, params, showing)
        for _ in range(3):
            other = sensed_state(_perturb_hidden(world, rng), params, showing)
            np.testing.assert_array_equal(view.f, other.f)
            np.testing.assert_array_equal(view.i, other.i)
            checked += 1
        env.step(idm.act({}, env.snapshot()))
    assert checked >= 30


def test_a_perturbed_world_does_differ_under_the_oracle_view():
    params = make_params("case2", planner_view="oracle")
    env = roundabout_env.RoundaboutParallelEnv.from_params(params)
    env.reset(seed=5)
    world = env.world
    showing = np.zeros(world.n, dtype=bool)  # nobody indicates
    other = planner_view(_perturb_hidden(world, np.random.default_rng(0)), params, showing)
    assert not np.array_equal(planner_view(world, params, showing).f, other.f)
    np.testing.assert_array_equal(planner_view(world, params, showing).f, world.f)


def test_snapshot_shows_hdvs_through_the_population_model_and_cavs_as_they_are():
    env = roundabout_env.parallel_env("case2")
    env.reset(seed=11)
    world, snap = env.world, env.snapshot()
    mean = population_means(env.params)
    hdv = np.flatnonzero((world.i[I_IS_CAV] == 0) & (world.i[I_STATUS] == ACTIVE))
    cav = np.flatnonzero(world.i[I_IS_CAV] == 1)
    assert hdv.size > 0
    np.testing.assert_array_equal(snap.state.f[F_V0, hdv], mean.v0)
    np.testing.assert_array_equal(snap.state.f[F_CRIT_GAP, hdv], mean.crit_gap)
    np.testing.assert_array_equal(snap.state.f[F_HEADWAY, hdv], mean.headway)
    np.testing.assert_array_equal(snap.state.f[F_REACTION, hdv], mean.reaction)
    np.testing.assert_array_equal(snap.state.i[I_TRAITS, hdv], 0)
    assert np.all(snap.state.i[I_DRIVER_TYPE, hdv] == 1)
    np.testing.assert_array_equal(snap.state.i[I_PLAN_LANE, hdv], world.i[I_LANE, hdv])
    np.testing.assert_array_equal(snap.state.f[:, cav], world.f[:, cav])
    np.testing.assert_array_equal(snap.state.i[:, cav], world.i[:, cav])
    assert not snap.state.f.flags.writeable and not snap.indicators.flags.writeable


def test_hdvs_that_have_not_arrived_are_absent_from_the_view():
    env = roundabout_env.parallel_env("demand")
    env.reset(seed=2)
    world, view = env.world, env.snapshot().state
    waiting = np.flatnonzero((world.i[I_IS_CAV] == 0) & (world.i[I_STATUS] == WAITING))
    assert waiting.size > 0
    assert np.all(np.isinf(view.f[F_SPAWN_TIME, waiting]))
    assert np.all(view.i[I_ARM_OUT, waiting] == 0) and np.all(view.i[I_ARM_IN, waiting] == 0)


def _hidden_world(monkeypatch, seed):
    """Make ``transition.start`` redraw the HDV drivers' internals of the initial world."""
    draw = transition.initial_state
    rng = np.random.default_rng(seed)
    monkeypatch.setattr(transition, "initial_state",
                        lambda params, world_rng: _perturb_hidden(draw(params, world_rng), rng))


@pytest.mark.parametrize("name, overrides", [("idm", {}), ("nash", {}), ("stackelberg", {}),
                                             ("mcts-d8", {"iterations": 30}),
                                             ("mcts-d8-belief", {"iterations": 30}),
                                             ("mcts-d8-hv", {"iterations": 30}),
                                             ("mcts-d8-hv-cl", {"iterations": 30}), ("ppo", {}),
                                             ("distilled", {}), ("distilled+shield", {})])
def test_no_planner_can_tell_worlds_apart_that_differ_only_in_hidden_fields(
        monkeypatch, name, overrides):
    decisions, views = [], []
    for perturb in (False, True):
        if perturb:
            _hidden_world(monkeypatch, 3)
        env = roundabout_env.parallel_env("case2", indicator_reliability=0.0)
        obs, _ = env.reset(seed=7)
        snap = env.snapshot()
        planner = planners.make(name, **overrides)
        planner.reset(1)
        decisions.append(planner.act(obs, snap))
        views.append((env.world.f.copy(), snap.state.f.copy(), snap.state.i.copy(), obs))
    assert not np.array_equal(views[0][0], views[1][0])  # the true worlds differ
    np.testing.assert_array_equal(views[0][1], views[1][1])
    np.testing.assert_array_equal(views[0][2], views[1][2])
    for agent in views[0][3]:
        np.testing.assert_array_equal(views[0][3][agent], views[1][3][agent])
    assert decisions[0] == decisions[1]


def _one_hdv(stage, lane, arm_out, s):
    params = make_params("case2", n_cav=0, n_hdv=1, hdv_on_ring=0)
    world = roundabout_env.WorldState.empty(1)
    place(world, 0, params, stage=stage, arm_in=0, arm_out=arm_out, lane=lane, s=s,
          speed=5.0, is_cav=False)
    return world, params


@pytest.mark.parametrize("lane, signalling, arm_out, expected", [
    (1, True, 1, 1),    # right lane, indicating: the first exit (right turn)
    (1, False, 2, 2),   # right lane, no indicator: straight on
    (0, False, 3, 3),   # left lane: the left turn
    (0, False, 0, 3),   # a U-turn is guessed as the left turn
])
def test_the_guessed_exit_of_an_entering_hdv(lane, signalling, arm_out, expected):
    world, params = _one_hdv(ENTRY_LINE, lane, arm_out, 5.0)
    users = np.array([signalling])
    showing = indicators(world, params, users)
    assert showing[0] == (signalling and arm_out == 1)
    assert guessed_exits(world, params, showing, np.array([0]))[0] == expected


def test_the_indicator_shows_only_before_the_next_exit():
    geo = make_params("case2").geometry
    s_ring = ((geo.diverge_theta[2, 1] - 0.3) % (2 * np.pi)) * geo.ring_radius[1]
    for arm_out, shows in ((2, True), (3, False)):
        world, params = _one_hdv(RING, 1, arm_out, s_ring)  # just before arm 2's exit
        showing = indicators(world, params, np.array([True]))
        assert showing[0] == shows
        assert guessed_exits(world, params, showing, np.array([0]))[0] == (2 if shows else 3)
        assert not indicators(world, params, np.array([False]))[0]


def test_the_share_of_drivers_using_the_indicator_is_the_configured_reliability():
    params = make_params("case2", indicator_reliability=0.3)
    rng = np.random.default_rng(0)
    users = np.concatenate([indicator_users(50, params, rng) for _ in range(400)])
    n = users.size
    assert abs(users.mean() - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n)


@pytest.mark.parametrize("field, value", [("planner_view", "god"),
                                          ("indicator_reliability", 1.5)])
def test_bad_view_settings_are_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        make_params("case2", **{field: value})
