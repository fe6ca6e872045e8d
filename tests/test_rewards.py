import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from roundabout_env.credit import (
    CREDIT_CODES,
    CREDIT_METHODS,
    MAX_EXACT_PLAYERS,
    credit,
    credit_kernel,
    grand_coalition_value,
    pairwise_game_values,
    pairwise_shapley,
    shapley_from_values,
)
from roundabout_env.dynamics import Controls, step
from roundabout_env.geometry import CF_X, CF_Y, ENTRY_LINE, RING
from roundabout_env.rewards import (
    C_COMFORT,
    C_EFF,
    C_LANE,
    C_SAFETY,
    PAIR_C2C,
    PAIR_C2H,
    PaperRewardConfig,
    components_kernel,
    conflict_distances,
    cooperation_coefficients,
    cooperative_rewards,
    credits_kernel,
    interaction_matrix,
    paper_rewards,
    q_comfort,
    q_eff,
    q_lane,
    q_safety,
    reward_components,
)
from roundabout_env.scenarios import initial_state
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_ACCEL,
    F_E,
    F_ODOMETER,
    F_PSI,
    F_V,
    F_X,
    F_Y,
    F_YAW_RATE,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    OFFROAD,
    WAITING,
    WorldState,
)


def _world(n, status=ACTIVE, is_cav=1):
    st_ = WorldState.empty(n)
    st_.i[I_STATUS] = status
    st_.i[I_IS_CAV] = is_cav
    return st_


def _game(n, seed):
    rng = np.random.default_rng(seed)
    rewards = rng.normal(-1.0, 2.0, n)
    upper = np.triu(rng.normal(-0.5, 1.0, (n, n)), 1)
    return rewards, upper + upper.T


def _brute_shapley(value, n):
    """Shapley value by averaging marginal contributions over all n! join orders."""
    phi = np.zeros(n)
    orders = list(itertools.permutations(range(n)))
    for order in orders:
        mask = 0
        for i in order:
            phi[i] += value[mask | (1 << i)] - value[mask]
            mask |= 1 << i
    return phi / len(orders)


# -- config ------------------------------------------------------------------------------


def test_config_defaults_and_vector():
    cfg = PaperRewardConfig()
    assert cfg.lambda_cav == 0.5 and cfg.lambda_hdv == 0.4 and cfg.credit_method == "shapley"
    assert cfg.vector.shape == (14,) and not cfg.vector.flags.writeable
    assert cfg.vector[0] == cfg.w_c2c and cfg.vector[-1] == cfg.w_exit
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.w_v = 1.0


@pytest.mark.parametrize("name, value", [
    ("w_c2c", -1.0), ("w_v", math.nan), ("w_exit", math.inf), ("terminal_penalty", "10"),
    ("lambda_cav", 1.5), ("lambda_hdv", -0.1), ("c2b_violation_penalty", 0.0),
    ("distance_floor", 0.0), ("credit_method", "nash"), ("w_coalition", -0.5),
])
def test_config_rejects_bad_values_by_name(name, value):
    with pytest.raises(ValueError, match=name):
        PaperRewardConfig(**{name: value})


# -- Q_safety ----------------------------------------------------------------------------

CFG = PaperRewardConfig(w_c2c=2.0, w_c2h=3.0, w_c2b=4.0, c2b_violation_penalty=10.0,
                        terminal_penalty=7.0, w_v=0.1, w_p=2.0, w_progress=3.0, w_a=0.1,
                        w_phi=0.4, w_jerk=0.01, w_position=0.3, w_trans=0.6, w_exit=5.0)
# Slots 0, 1 CAVs, 2 HDV, 3 a waiting CAV.
PAIRS = dict(pair_i=np.array([0, 0, 1, 3]), pair_j=np.array([1, 2, 2, 0]),
             pair_q=np.array([0.5, 0.3, 0.2, 0.4]),
             pair_kind=np.array([PAIR_C2C, PAIR_C2H, PAIR_C2H, PAIR_C2C]))
PHI = np.array([0.0, -0.25, -np.inf, -np.inf])


def _safety_world():
    before = _world(4)
    before.i[I_IS_CAV, 2] = 0
    before.i[I_STATUS, 3] = WAITING
    return before, before.copy()


def test_q_safety_hand_computed():
    before, after = _safety_world()
    q = q_safety(before, after, **PAIRS, phi_c2b=PHI, config=CFG)
    # 0: -2*0.5 (C2C with 1) - 3*0.3 (C2H with 2) - 2*0.4 (C2C with 3, inactive)
    # 1: -2*0.5 - 3*0.2 + 4*(-0.25); 2 (HDV): -3*0.3 - 3*0.2 + 4*(-10) (capped -inf)
    np.testing.assert_allclose(q, [-2.7, -2.6, -41.5, 0.0], rtol=1e-12)


def test_q_safety_terminal_penalty_and_default_cap():
    before, after = _safety_world()
    after.i[I_STATUS, 1] = COLLIDED
    after.i[I_STATUS, 0] = OFFROAD
    q = q_safety(before, after, **PAIRS, phi_c2b=PHI, config=CFG)
    np.testing.assert_allclose(q[:2], [-2.7 - 7.0, -2.6 - 7.0], rtol=1e-12)
    none = dict(pair_i=[], pair_j=[], pair_q=[], pair_kind=[])
    q = q_safety(before, before, **none, phi_c2b=PHI)
    np.testing.assert_allclose(q, [0.0, -0.25, -10.0, 0.0])


@pytest.mark.parametrize("change, match", [
    (dict(pair_i=np.array([0, 0, 1, 4])), "vehicle slots"),
    (dict(pair_j=np.array([0, 2, 2, 0])), "vehicle slots"),
    (dict(pair_q=np.array([0.5, -0.3, 0.2, 0.4])), "pair_q"),
    (dict(pair_q=np.array([0.5, np.nan, 0.2, 0.4])), "pair_q"),
    (dict(pair_kind=np.array([0, 1, 2, 0])), "pair_kind"),
    (dict(pair_kind=np.array([0, 1, 1])), "pair_kind"),
    (dict(phi_c2b=np.array([0.0, 0.1, 0.0, 0.0])), "phi_c2b"),
    (dict(phi_c2b=np.array([0.0, np.nan, 0.0, 0.0])), "phi_c2b"),
    (dict(phi_c2b=np.zeros(3)), "phi_c2b"),
])
def test_q_safety_rejects_malformed_inputs(change, match):
    before, after = _safety_world()
    kwargs = {**PAIRS, "phi_c2b": PHI, **change}
    with pytest.raises(ValueError, match=match):
        q_safety(before, after, **kwargs)


# -- Q_eff, Q_comfort, Q_lane ------------------------------------------------------------


def test_q_eff_hand_computed(params):
    before = _world(2)
    before.i[I_STATUS, 1] = WAITING
    before.f[F_ODOMETER] = 10.0
    after = before.copy()
    after.f[F_V] = 4.0
    after.f[F_E] = 0.5
    after.f[F_ODOMETER] = 11.2
    # -0.1 (4 - 6)^2 - 2 * 0.5^2 + 3 * 1.2 / (6 * 0.2); the waiting slot gets 0.
    np.testing.assert_allclose(q_eff(before, after, params, CFG), [2.1, 0.0], rtol=1e-12)
    np.testing.assert_allclose(q_eff(before, after, params)[0], -0.02 * 4 - 0.05 * 0.25)


def test_q_comfort_hand_computed(params):
    before = _world(2)
    before.f[F_ACCEL] = 1.0
    after = before.copy()
    after.f[F_ACCEL] = [2.0, -3.0]
    after.f[F_YAW_RATE] = [0.5, 0.0]
    # -0.1 * 2^2 - 0.4 * 0.5^2 - 0.01 * ((2 - 1) / 0.2)^2 and -0.1 * 9 - 0.01 * (4 / 0.2)^2
    np.testing.assert_allclose(q_comfort(before, after, params, CFG), [-0.75, -4.9],
                               rtol=1e-12)
    np.testing.assert_allclose(q_comfort(before, after, params)[0], -0.02 * 4 - 0.2 * 0.25)


def test_q_lane_hand_computed():
    before = _world(7)
    before.i[I_STATUS, 5] = WAITING
    after = before.copy()
    after.i[I_STAGE] = RING
    after.i[I_LANE] = [0, 1, 1, 0, 1, 0, 0]
    after.i[I_PLAN_LANE] = [1, 1, 1, 1, 1, 0, 1]
    after.i[I_LC_RESULT] = [0, 1, 0, 0, -1, 1, 1]
    after.i[I_STAGE, 3] = ENTRY_LINE  # an HDV-like plan to change lanes later: no cost yet
    after.i[I_STATUS, 2] = EXITED
    expected = [-0.3,  # wrong ring lane
                -0.6,  # granted lane change
                5.0,  # exited
                0.0,  # not on the ring
                0.0,  # refused lane change
                0.0,  # not active at the start of the step
                -0.9]  # both
    np.testing.assert_allclose(q_lane(before, after, CFG), expected, rtol=1e-12)


def test_reward_components_match_the_single_components(params):
    before, after = _safety_world()
    after.f[F_V] = [3.0, 5.0, 7.0, 0.0]
    after.f[F_ACCEL] = [1.0, -2.0, 0.5, 0.0]
    after.i[I_LC_RESULT, 1] = 1
    comps = reward_components(before, after, params, **PAIRS, phi_c2b=PHI, config=CFG)
    np.testing.assert_array_equal(comps[C_SAFETY],
                                  q_safety(before, after, **PAIRS, phi_c2b=PHI, config=CFG))
    np.testing.assert_array_equal(comps[C_EFF], q_eff(before, after, params, CFG))
    np.testing.assert_array_equal(comps[C_COMFORT], q_comfort(before, after, params, CFG))
    np.testing.assert_array_equal(comps[C_LANE], q_lane(before, after, CFG))


# -- cooperative reward ------------------------------------------------------------------

COMPS = np.array([[-1.0, -2.0, 0.0],  # safety
                  [-0.5, 0.0, -1.0],  # eff
                  [-0.2, -0.4, 0.0],  # comfort
                  [0.0, 1.0, 0.0]])  # lane


def test_cooperative_rewards_hand_computed():
    # shared = [-1.5, -1, -1], self = [-1.7, -1.4, -1]; (self + 0.5 * others) / (1 + 0.5 * 2)
    r = cooperative_rewards(COMPS, np.full(3, 0.5))
    np.testing.assert_allclose(r, [-1.35, -1.325, -1.125], rtol=1e-12)
    # Summed, shared parts keep weight 1 and comfort gets 1 / (1 + lambda (N - 1)).
    assert math.isclose(r.sum(), -3.5 - 0.6 / 2.0)
    lam = cooperation_coefficients(np.array([1, 0, 1]))
    np.testing.assert_array_equal(lam, [0.5, 0.4, 0.5])
    r = cooperative_rewards(COMPS, lam)
    assert math.isclose(r[1], (-1.4 + 0.4 * -2.5) / 1.8)


def test_cooperative_rewards_selfish_and_single():
    np.testing.assert_allclose(cooperative_rewards(COMPS, np.zeros(3)), COMPS.sum(axis=0))
    np.testing.assert_allclose(cooperative_rewards(COMPS[:, :1], [0.5]), [-1.7])
    with pytest.raises(ValueError, match="components"):
        cooperative_rewards(COMPS[:3], np.zeros(3))


def test_interaction_matrix_only_c2c_pairs_between_players():
    pi = np.array([0, 1, 0, 4, 2])
    pj = np.array([1, 4, 2, 3, 4])
    q = np.array([0.5, 0.2, 0.3, 0.9, 0.7])
    kind = np.array([PAIR_C2C, PAIR_C2C, PAIR_C2H, PAIR_C2C, PAIR_C2H])
    w = interaction_matrix(np.array([0, 1, 4]), 5, pi, pj, q, kind, 2.0)
    np.testing.assert_allclose(w, -2.0 * np.array([[0, 0.5, 0], [0.5, 0, 0.2], [0, 0.2, 0]]))


def test_interaction_matrix_and_distances_reject_bad_slots(params):
    pairs = dict(pair_i=[0], pair_j=[1], pair_q=[0.5], pair_kind=[PAIR_C2C])
    for slots in ([0, 0], [0, 5], [-1]):
        with pytest.raises(ValueError, match="slots"):
            interaction_matrix(np.array(slots), 5, **pairs, w_coalition=1.0)
        with pytest.raises(ValueError, match="slots"):
            conflict_distances(_world(5), np.array(slots), params)
    with pytest.raises(ValueError, match="vehicle slots"):
        interaction_matrix(np.array([0, 1]), 5, **{**pairs, "pair_j": [7]}, w_coalition=1.0)


def test_worlds_must_have_the_same_slots(params):
    with pytest.raises(ValueError, match="same slots"):
        q_eff(_world(3), _world(4), params)
    with pytest.raises(ValueError, match="same slots"):
        q_lane(_world(3), _world(4))


# -- credit allocation -------------------------------------------------------------------


@given(n=st.integers(1, 8), seed=st.integers(0, 2**32 - 1))
def test_shapley_efficient_and_equal_to_the_closed_form(n, seed):
    rewards, w = _game(n, seed)
    phi = credit(rewards, w, "shapley")
    assert math.isclose(phi.sum(), grand_coalition_value(rewards, w), rel_tol=1e-12,
                        abs_tol=1e-12)
    values = pairwise_game_values(rewards, w)
    assert math.isclose(values[-1], grand_coalition_value(rewards, w), rel_tol=1e-12,
                        abs_tol=1e-12)
    np.testing.assert_allclose(phi, rewards + 0.5 * w.sum(axis=1), rtol=1e-12, atol=1e-12)


@given(n=st.integers(1, 5), seed=st.integers(0, 2**32 - 1))
def test_enumeration_matches_all_join_orders_for_any_game(n, seed):
    rng = np.random.default_rng(seed)
    values = rng.normal(size=1 << n)
    values[0] = 0.0
    np.testing.assert_allclose(shapley_from_values(values, n), _brute_shapley(values, n),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", range(1, 9))
def test_additive_game_gives_the_individual_rewards(n):
    rewards, _ = _game(n, n)
    np.testing.assert_allclose(credit(rewards, np.zeros((n, n))), rewards, rtol=1e-13,
                               atol=1e-13)


def test_pairwise_game_values_small_case():
    rewards = np.array([1.0, 2.0, 4.0])
    w = np.array([[0.0, -0.5, 0.25], [-0.5, 0.0, -1.0], [0.25, -1.0, 0.0]])
    # masks: {0}, {1}, {0,1}, {2}, {0,2}, {1,2}, {0,1,2}
    np.testing.assert_allclose(pairwise_game_values(rewards, w),
                               [0, 1, 2, 2.5, 4, 5.25, 5, 5.75])
    np.testing.assert_allclose(credit(rewards, w), [1.0 - 0.125, 2.0 - 0.75, 4.0 - 0.375])


def test_symmetric_players_get_equal_credit():
    rewards = np.array([-1.5, -1.5, 0.3, -2.0])
    w = np.array([[0.0, -0.7, -0.2, -0.4],
                  [-0.7, 0.0, -0.2, -0.4],
                  [-0.2, -0.2, 0.0, -0.1],
                  [-0.4, -0.4, -0.1, 0.0]])
    phi = credit(rewards, w)
    assert phi[0] == pytest.approx(phi[1], rel=1e-14)


@pytest.mark.parametrize("n", [2, 5, 8])
def test_null_player_gets_zero(n):
    rewards, w = _game(n, 7)
    rewards[1] = 0.0
    w[1, :] = 0.0
    w[:, 1] = 0.0
    assert credit(rewards, w)[1] == 0.0


def test_beyond_the_enumeration_limit_the_closed_form_is_used():
    rewards, w = _game(MAX_EXACT_PLAYERS + 1, 3)
    np.testing.assert_array_equal(credit(rewards, w), pairwise_shapley(rewards, w))
    rewards, w = _game(10, 3)
    np.testing.assert_allclose(credit(rewards, w), pairwise_shapley(rewards, w), rtol=1e-12)


def test_equal_and_distance_weighted_split_the_grand_value():
    rewards = np.array([1.0, 2.0, 3.0])
    w = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(credit(rewards, w, "equal"), [5.0 / 3] * 3)
    # inverse distances with the 1 m floor: [1, 1/2, 1/4] -> shares [4/7, 2/7, 1/7]
    got = credit(rewards, w, "distance_weighted", distances=np.array([0.5, 2.0, 4.0]))
    np.testing.assert_allclose(got, 5.0 * np.array([4, 2, 1]) / 7.0)
    got = credit(rewards, w, "distance_weighted", distances=np.array([0.5, 2.0, 4.0]),
                 distance_floor=0.25)
    np.testing.assert_allclose(got, 5.0 * np.array([8, 2, 1]) / 11.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(method="nash"), "unknown credit method"),
    (dict(interactions=np.array([[0.0, 1.0], [0.5, 0.0]])), "symmetric"),
    (dict(interactions=np.array([[1.0, 0.0], [0.0, 0.0]])), "zero diagonal"),
    (dict(interactions=np.zeros((3, 3))), r"\[N, N\]"),
    (dict(rewards=np.array([-np.inf, 0.0])), "finite"),
    (dict(rewards=np.zeros((2, 1))), "1-D"),
    (dict(method="distance_weighted"), "needs distances"),
    (dict(method="distance_weighted", distances=np.array([1.0, -1.0])), "distances"),
    (dict(method="distance_weighted", distances=np.array([1.0, np.inf])), "distances"),
    (dict(method="distance_weighted", distances=np.array([1.0, 2.0]), distance_floor=0.0),
     "distance_floor"),
])
def test_credit_rejects_bad_inputs(kwargs, match):
    args = {"rewards": np.zeros(2), "interactions": np.zeros((2, 2)), **kwargs}
    with pytest.raises(ValueError, match=match):
        credit(**args)


def test_no_players():
    assert credit(np.zeros(0), np.zeros((0, 0))).shape == (0,)


# -- distances ---------------------------------------------------------------------------


def test_conflict_distances(params):
    state = _world(4)
    cf = params.geometry.conflicts
    state.f[F_X] = [cf[0, CF_X], 200.0, 200.0, 200.0]
    state.f[F_Y] = [cf[0, CF_Y], 0.0, 3.0, 2.0]
    state.f[F_PSI] = 0.0
    state.i[I_STATUS, 3] = EXITED  # would overlap slot 2, but is gone
    d = conflict_distances(state, np.array([0, 1, 2]), params)
    np.testing.assert_allclose(d, [0.0, 3.0 - 1.8, 3.0 - 1.8], atol=1e-12)


# -- paper_rewards -----------------------------------------------------------------------


@pytest.fixture
def case2_step(params):
    rng = np.random.default_rng(3)
    before = initial_state(params, rng)
    after = step(before, Controls.idle(before.n), params, rng)
    cavs = np.flatnonzero((before.i[I_IS_CAV] == 1) & (before.i[I_STATUS] == ACTIVE))
    hdv = int(np.flatnonzero(before.i[I_IS_CAV] == 0)[0])
    pairs = dict(pair_i=np.array([cavs[0], cavs[1], cavs[0], cavs[2]]),
                 pair_j=np.array([cavs[1], cavs[2], hdv, hdv]),
                 pair_q=np.array([0.6, 0.2, 0.4, 0.1]),
                 pair_kind=np.array([PAIR_C2C, PAIR_C2C, PAIR_C2H, PAIR_C2H]))
    phi = np.zeros(before.n)
    phi[cavs[3]] = -0.5
    return before, after, cavs, pairs, phi


def test_paper_rewards_is_the_shapley_credit_of_the_cooperative_rewards(params, case2_step):
    before, after, cavs, pairs, phi = case2_step
    assert cavs.size == 4
    got = paper_rewards(before, after, cavs, params, **pairs, phi_c2b=phi)
    comps = reward_components(before, after, params, **pairs, phi_c2b=phi)
    r = cooperative_rewards(comps[:, cavs], np.full(4, 0.5))
    w = interaction_matrix(cavs, before.n, **pairs, w_coalition=1.0)
    np.testing.assert_allclose(got, pairwise_shapley(r, w), rtol=1e-12)
    np.testing.assert_allclose(got, r + 0.5 * w.sum(axis=1), rtol=1e-12)
    # the first C2C pair's 0.6 costs CAVs 0 and 1 half of w_coalition * 0.6 beyond R
    assert got[0] == pytest.approx(r[0] - 0.3, rel=1e-12)
    total = grand_coalition_value(r, w)
    for method in ("equal", "distance_weighted"):
        alt = paper_rewards(before, after, cavs, params, **pairs, phi_c2b=phi, method=method)
        assert alt.sum() == pytest.approx(total, rel=1e-12)
    cfg = PaperRewardConfig(credit_method="equal")
    np.testing.assert_allclose(paper_rewards(before, after, cavs, params, **pairs,
                                             phi_c2b=phi, config=cfg), np.full(4, total / 4))


def test_paper_rewards_penalise_a_cav_for_its_own_risks(params, case2_step):
    before, after, cavs, pairs, phi = case2_step
    base = paper_rewards(before, after, cavs, params, **pairs, phi_c2b=phi)
    riskier = {**pairs, "pair_q": pairs["pair_q"] * np.array([2.0, 1.0, 1.0, 1.0])}
    worse = paper_rewards(before, after, cavs, params, **riskier, phi_c2b=phi)
    assert np.all(worse < base)  # cooperative: everyone shares a conflict's cost ...
    drop = base - worse
    assert drop[0] == pytest.approx(drop[1]) and drop[0] > 2.0 * drop[2]  # ... its pair most


def test_paper_rewards_rejects_bad_slots_and_method(params, case2_step):
    before, after, cavs, pairs, phi = case2_step
    hdv = int(np.flatnonzero(before.i[I_IS_CAV] == 0)[0])
    for slots in ([cavs[0], cavs[0]], [cavs[0], hdv], [before.n]):
        with pytest.raises(ValueError, match="slots"):
            paper_rewards(before, after, np.array(slots), params, **pairs, phi_c2b=phi)
    with pytest.raises(ValueError, match="unknown credit method"):
        paper_rewards(before, after, cavs, params, **pairs, phi_c2b=phi, method="nash")
    assert paper_rewards(before, after, np.zeros(0, dtype=np.int64), params, **pairs,
                         phi_c2b=phi).shape == (0,)


@pytest.mark.parametrize("method", CREDIT_METHODS)
@pytest.mark.parametrize("seed", range(3))
def test_credit_kernel_matches_credit(method, seed):
    rng = np.random.default_rng(seed)
    n = 5
    r = rng.normal(size=n)
    w = np.triu(-rng.random((n, n)), 1)
    w = w + w.T
    d = rng.uniform(0.0, 20.0, n)
    want = credit(r, w, method, distances=d, distance_floor=1.0)
    got = credit_kernel(r, w, CREDIT_CODES[method], d, 1.0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method", CREDIT_METHODS)
def test_credits_kernel_is_paper_rewards_for_the_live_agents(params, case2_step, method):
    before, after, cavs, pairs, phi = case2_step
    cfg = params.paper_reward
    want = paper_rewards(before, after, cavs, params, **pairs, phi_c2b=phi, method=method)
    comps = components_kernel(before.f, before.i, after.f, after.i, pairs["pair_i"],
                              pairs["pair_j"], pairs["pair_q"], pairs["pair_kind"], phi,
                              cfg.vector, params.dynamics.v_des, params.dynamics.dt)
    veh = params.vehicle

    def kernel(slots, i_b):
        return credits_kernel(comps, i_b, after.f, after.i, slots, pairs["pair_i"],
                              pairs["pair_j"], pairs["pair_q"], pairs["pair_kind"],
                              cfg.lambda_cav, cfg.w_coalition, CREDIT_CODES[method],
                              cfg.distance_floor, params.geometry.conflicts, veh.length,
                              veh.width)

    np.testing.assert_allclose(kernel(cavs, before.i), want, rtol=1e-12)
    # a planned agent off the road at the step's start is not a player and gets 0
    gone = before.i.copy()
    gone[I_STATUS, cavs[3]] = COLLIDED
    got = kernel(cavs, gone)
    assert got[3] == 0.0
    live = before.copy()
    live.i[:] = gone
    np.testing.assert_allclose(got[:3], paper_rewards(live, after, cavs[:3], params, **pairs,
                                                      phi_c2b=phi, method=method), rtol=1e-12)
