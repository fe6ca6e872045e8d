"""planners.belief: the MCTS's belief over the hidden HDV drivers and exits."""

import numpy as np
import pytest

import planners
from planners.belief import BeliefConfig, DriverBelief
from planners.rollout import (
    D_ARM_OUT,
    D_CRIT_GAP,
    D_HEADWAY,
    D_REACTION,
    D_TRAITS,
    D_TYPE,
    D_V0,
    apply_draws,
    no_draws,
    nominal_step,
)
from roundabout_env.actions import ACCEL_FRACTIONS
from roundabout_env.geometry import ENTRY_LINE, EXIT_ARC, RING
from roundabout_env.routes import ring_exit_arc_length
from roundabout_env.safety.params import nominal_kernel
from roundabout_env.scenarios import make_params
from roundabout_env.state import (
    EXITED,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_RING_EXIT_S,
    F_S,
    F_V0,
    I_ARM_OUT,
    I_DRIVER_TYPE,
    I_STATUS,
    I_TRAITS,
    WorldState,
)
from tests.conftest import place, run_planner_steps


def _world(stage, lane, s, arm_out=2, n_cav=0):
    params = make_params("case2", n_cav=0, n_hdv=1, hdv_on_ring=0)
    world = WorldState.empty(1 + n_cav)
    place(world, 0, params, stage=stage, arm_in=0, arm_out=arm_out, lane=lane, s=s,
          speed=5.0, is_cav=False)
    for v in range(1, 1 + n_cav):
        place(world, v, params, stage=ENTRY_LINE, arm_in=2, arm_out=3, lane=1, s=5.0,
              speed=4.0, is_cav=True, agent=v - 1)
    return world, params


def _belief(world, params, showing, n_particles=32, seed=0):
    belief = DriverBelief(BeliefConfig(n_particles=n_particles), world.n,
                          np.random.default_rng(seed))
    levels = params.dynamics.a_max * np.asarray(ACCEL_FRACTIONS)
    belief.update(world, np.array(showing), params, nominal_kernel(params), levels)
    return belief, levels


@pytest.mark.parametrize("lane, showing", [(1, False), (1, True), (0, False)])
def test_exit_probabilities_of_an_entering_hdv_are_the_hand_computed_posterior(lane, showing):
    world, params = _world(ENTRY_LINE, lane, 5.0)
    belief, _ = _belief(world, params, [showing])
    u = params.scenario.u_turn_prob
    p_other = (1.0 - u) / 3.0
    r = params.observation.indicator_reliability
    expected = np.zeros(4)
    if lane == 1 and showing:
        expected[1] = 1.0  # the first exit: a right turn
    elif lane == 1:
        expected[1], expected[2] = p_other * (1.0 - r), p_other  # right (unsignalled), straight
    else:
        expected[3], expected[0] = p_other, u  # left turn, U-turn
    np.testing.assert_allclose(belief.exit_probs[0], expected / expected.sum(), atol=1e-12)


def test_exit_probabilities_on_the_ring_exclude_passed_exits_and_weigh_the_lane():
    geo = make_params("case2").geometry
    s_ring = ((geo.diverge_theta[2, 1] - 0.3) % (2 * np.pi)) * geo.ring_radius[1]
    world, params = _world(RING, 1, s_ring)  # outer lane, past arm 1's exit, before arm 2's
    belief, _ = _belief(world, params, [False])
    u = params.scenario.u_turn_prob
    p_other = (1.0 - u) / 3.0
    r = params.observation.indicator_reliability
    q = params.hdv.exit_lane_change_prob  # an outer-lane car turning left / U-turning
    expected = np.array([u * q, 0.0, p_other * (1.0 - r), p_other * q])
    np.testing.assert_allclose(belief.exit_probs[0], expected / expected.sum(), atol=1e-12)


def test_an_hdv_on_its_exit_arc_has_no_exit_to_draw():
    world, params = _world(EXIT_ARC, 1, 2.0, arm_out=1)
    belief, _ = _belief(world, params, [False])
    assert belief.exit_probs[0].sum() == 0.0
    assert np.all(belief.sample(20, world)[:, D_ARM_OUT, 0] == -1)


def test_samples_follow_the_exit_distribution_and_the_particle_weights():
    world, params = _world(ENTRY_LINE, 1, 5.0)
    belief, _ = _belief(world, params, [False], n_particles=8)
    belief.log_weights[0] = -np.inf
    belief.log_weights[0, [2, 5]] = 0.0
    draws = belief.sample(4000, world)
    assert set(np.unique(draws[:, D_V0, 0])) == set(belief.particles[[2, 5], D_V0, 0])
    share_2 = np.mean(draws[:, D_V0, 0] == belief.particles[2, D_V0, 0])
    assert abs(share_2 - 0.5) < 4 * np.sqrt(0.25 / 4000)
    arms = draws[:, D_ARM_OUT, 0]
    assert set(np.unique(arms)) == {1.0, 2.0}
    p1 = belief.exit_probs[0, 1]
    assert abs(np.mean(arms == 1) - p1) < 4 * np.sqrt(p1 * (1 - p1) / 4000)


def test_the_prior_particles_are_the_population_sampler_s_drivers():
    world, params = _world(ENTRY_LINE, 1, 5.0)
    belief, _ = _belief(world, params, [False], n_particles=400)
    h = params.hdv
    v0 = belief.particles[:, D_V0, 0]
    types = belief.particles[:, D_TYPE, 0].astype(int)
    np.testing.assert_allclose(v0 / np.asarray(h.type_v0_factor)[types] / h.v0_mean, 1.0,
                               atol=h.v0_spread + 1e-12)
    shares = np.bincount(types, minlength=3) / types.size
    assert np.all(np.abs(shares - np.asarray(h.type_shares)) < 4 * np.sqrt(0.25 / 400))
    assert np.all(belief.log_weights[0] == 0.0)


def test_the_true_driver_keeps_the_highest_weight_and_the_posterior_moves_toward_it():
    world, params = _world(ENTRY_LINE, 1, 2.0)
    world.f[F_V0, 0] = 8.5  # a fast driver, far from the prior mean
    belief, levels = _belief(world, params, [False])
    belief.particles[0, D_V0, 0] = world.f[F_V0, 0]
    belief.particles[0, D_CRIT_GAP, 0] = world.f[F_CRIT_GAP, 0]
    belief.particles[0, D_HEADWAY, 0] = world.f[F_HEADWAY, 0]
    belief.particles[0, D_REACTION, 0] = world.f[F_REACTION, 0]
    belief.particles[0, D_TYPE, 0] = world.i[I_DRIVER_TYPE, 0]
    belief.particles[0, D_TRAITS, 0] = world.i[I_TRAITS, 0]
    kp = nominal_kernel(params)
    geo = params.geometry.kernel_arrays
    idle = np.full(1, -1, dtype=np.int64)
    none = np.zeros(0, dtype=np.int64)
    prior_error = abs(belief.particles[:, D_V0, 0].mean() - 8.5)
    for _ in range(10):  # the true world without noise
        f, i = world.f.copy(), world.i.copy()
        nominal_step(f, i, world.t, idle, none, none, *geo, kp, levels)
        world = WorldState(f, i, world.t + params.dynamics.dt)
        belief.update(world, np.array([False]), params, kp, levels)
    assert belief.log_weights[0, 0] == 0.0
    w = np.exp(belief.log_weights[0])
    posterior_error = abs(w @ belief.particles[:, D_V0, 0] / w.sum() - 8.5)
    assert posterior_error < 0.5 * prior_error


def test_a_slot_given_to_a_new_vehicle_starts_from_the_prior_again():
    world, params = _world(ENTRY_LINE, 1, 5.0)
    belief, levels = _belief(world, params, [False], n_particles=8)
    kp = nominal_kernel(params)
    old = belief.particles[:, D_V0, 0].copy()
    belief.log_weights[0] = -np.arange(8.0)
    gone = WorldState(world.f.copy(), world.i.copy(), world.t + params.dynamics.dt)
    gone.i[I_STATUS, 0] = EXITED
    belief.update(gone, np.array([False]), params, kp, levels)
    back = WorldState(world.f.copy(), world.i.copy(), gone.t + params.dynamics.dt)
    belief.update(back, np.array([False]), params, kp, levels)
    assert np.all(belief.log_weights[0] == 0.0)
    assert not np.array_equal(belief.particles[:, D_V0, 0], old)


def test_apply_draws_sets_drivers_and_exits_and_leaves_cavs_and_exit_arcs_alone():
    geo = make_params("case2").geometry
    s_ring = ((geo.diverge_theta[2, 1] - 0.3) % (2 * np.pi)) * geo.ring_radius[1]
    world, _ = _world(RING, 1, s_ring, n_cav=1)
    f, i = world.f.copy(), world.i.copy()
    drawn = no_draws(1, world.n)[0]
    drawn[:, :] = 3.0
    drawn[D_ARM_OUT, 0] = 0.0
    apply_draws(f, i, drawn, geo.diverge_theta, geo.ring_radius)
    assert i[I_ARM_OUT, 0] == 0 and f[F_V0, 0] == 3.0 and f[F_CRIT_GAP, 0] == 3.0
    radius = geo.ring_radius[1]
    assert f[F_RING_EXIT_S, 0] == ring_exit_arc_length(f[F_S, 0] / radius, radius,
                                                      geo.diverge_theta[0, 1])
    np.testing.assert_array_equal(f[:, 1], world.f[:, 1])  # the CAV
    np.testing.assert_array_equal(i[:, 1], world.i[:, 1])
    exiting, _ = _world(EXIT_ARC, 1, 2.0, arm_out=1)
    f, i = exiting.f.copy(), exiting.i.copy()
    drawn = no_draws(1, 1)[0]
    drawn[D_ARM_OUT, 0] = 3.0
    apply_draws(f, i, drawn, geo.diverge_theta, geo.ring_radius)
    np.testing.assert_array_equal(f, exiting.f)  # NaN driver and an exit arc: unchanged
    np.testing.assert_array_equal(i, exiting.i)


def test_the_belief_draws_leave_the_rollout_noise_stream_alone_and_repeat_for_a_seed():
    runs = {}
    for name in ("mcts-d8", "mcts-d8-belief", "mcts-d8-belief"):
        planner = planners.make(name, iterations=20)
        taken = run_planner_steps(planner, steps=6, seed=4)
        runs.setdefault(name, []).append((taken, planner._rng.bit_generator.state))
    (taken_a, noise_a), (taken_b, noise_b) = runs["mcts-d8-belief"]
    assert taken_a == taken_b and noise_a == noise_b
    assert runs["mcts-d8"][0][1] == noise_a  # the same noise draws as without a belief


@pytest.mark.parametrize("field, value", [("n_particles", 0), ("floor", 0.0),
                                          ("lane_mismatch", 1.5)])
def test_bad_belief_settings_are_rejected_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        BeliefConfig(**{field: value})
