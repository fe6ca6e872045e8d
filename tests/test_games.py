import dataclasses
import itertools
import math

import numpy as np
import pytest

import roundabout_env
from baselines.games import (
    FAR_RATIO,
    STYLE_WEIGHTS,
    GameConfig,
    PayoffEvaluator,
    candidate_actions,
    make_config,
)
from baselines.idm import IdmPlanner
from roundabout_env.actions import ACCEL_FRACTIONS, N_ACCEL, continuous_equivalent, discrete_action
from roundabout_env.config import apply_overrides
from roundabout_env.dynamics import Controls, step
from roundabout_env.env import Snapshot
from roundabout_env.geometry import ENTRY_LINE, RING
from roundabout_env.hdv import lane_keeper
from roundabout_env.rewards import (
    C_COMFORT,
    C_EFF,
    C_LANE,
    C_SAFETY,
    PAIR_C2C,
    PAIR_C2H,
    reward_components,
)
from roundabout_env.safety.params import safety_vector
from roundabout_env.safety.risk import (
    SIDE_NONE,
    c2b_distance,
    c2b_penalty,
    instantaneous_risk,
    pair_distance,
    safe_distance,
    side_by_side,
    side_gap_d_safe,
    zone_count,
)
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    F_E,
    F_PHI,
    F_PSI,
    F_V,
    F_X,
    F_Y,
    I_IS_CAV,
    I_LANE,
    I_STATUS,
    OFFROAD,
    WorldState,
)
from tests.conftest import place


def scene(seed: int = 5, steps: int = 12, scenario: str = "case2") -> Snapshot:
    """A Case 2 world after ``steps`` steps of the rule-based policy: CAVs interacting."""
    env = roundabout_env.parallel_env(scenario)
    obs, _ = env.reset(seed=seed)
    idm = IdmPlanner()
    for _ in range(steps):
        obs, *_ = env.step(idm.act(obs, env.snapshot()))
    return env.snapshot()


def reference_payoffs(snap: Snapshot, slots: np.ndarray, accel: np.ndarray, lc: np.ndarray,
                      base_accel: np.ndarray, base_lc: np.ndarray, horizon: int,
                      style: np.ndarray, parallel: list | None = None) -> np.ndarray:
    """The payoff of the module docstring, from the public step and reward functions.

    ``parallel``: if given, one entry is appended per pair given the parallel-lane ``d_safe``.
    """
    params = apply_overrides(snap.params, {"noise_model": "none"})
    sp = safety_vector(params)
    w1 = {PAIR_C2C: params.safety.w1_cc, PAIR_C2H: params.safety.w1_ch}
    diag = math.hypot(params.vehicle.length, params.vehicle.width)
    rng = np.random.default_rng(0)
    state = snap.state.copy()
    n_v = state.n
    ctrl = Controls.idle(n_v)
    ctrl.accel[:] = base_accel
    ctrl.lane_change[:] = base_lc
    ctrl.accel[slots] = accel
    ctrl.lane_change[slots] = lc
    total = np.zeros(slots.shape[0])
    for _ in range(horizon):
        after = step(state, ctrl, params, rng)
        f, i = after.f, after.i
        pi, pj, pq, pk = [], [], [], []
        for a in slots:
            for b in range(n_v):
                if b == a or i[I_STATUS, a] != ACTIVE or i[I_STATUS, b] != ACTIVE or (
                        b in slots and b < a):
                    continue
                col = [[a], [b]]
                zones = zone_count(f[F_X, col[0]], f[F_Y, col[0]], f[F_X, col[1]],
                                   f[F_Y, col[1]], params)
                ds = safe_distance(f[F_V, col[0]], f[F_V, col[1]], f[F_PSI, col[0]],
                                   f[F_PSI, col[1]], i[I_LANE, col[0]].astype(float),
                                   i[I_LANE, col[1]].astype(float), zones, params)
                side = side_by_side(i, a, b, sp)
                if side != SIDE_NONE:
                    ds = np.array([side_gap_d_safe(side, f[F_PHI, a], f[F_PHI, b], sp)])
                    if parallel is not None:
                        parallel.append((a, b))
                centre = math.hypot(f[F_X, a] - f[F_X, b], f[F_Y, a] - f[F_Y, b])
                d = np.array([centre - diag]) if centre - diag >= FAR_RATIO * ds[0] else \
                    pair_distance(f[F_X, col[0]], f[F_Y, col[0]], f[F_PSI, col[0]],
                                  f[F_X, col[1]], f[F_Y, col[1]], f[F_PSI, col[1]], params)
                kind = PAIR_C2C if i[I_IS_CAV, b] == 1 else PAIR_C2H
                r = instantaneous_risk(d, ds, f[F_V, col[0]], f[F_V, col[1]], params)
                pi.append(a)
                pj.append(b)
                pk.append(kind)
                pq.append(w1[kind] * r[0])
        phi = np.zeros(n_v)
        live = [v for v in slots if i[I_STATUS, v] == ACTIVE]
        phi[live] = c2b_penalty(c2b_distance(f[F_X, live], f[F_Y, live], f[F_PSI, live],
                                             params), params)
        comps = reward_components(state, after, params, np.array(pi, dtype=np.int64),
                                  np.array(pj, dtype=np.int64), np.array(pq),
                                  np.array(pk, dtype=np.int64), phi)
        total += (style[:, 0] * comps[C_SAFETY, slots] + style[:, 1] * comps[C_COMFORT, slots]
                  + style[:, 2] * (comps[C_EFF, slots] + comps[C_LANE, slots]))
        crashed = np.isin(state.i[I_STATUS, slots], (COLLIDED, OFFROAD))
        total -= crashed * style[:, 0] * params.paper_reward.terminal_penalty
        state = after
    return total


@pytest.mark.parametrize("parallel_d_safe", [0.0, 1.0])
def test_rollout_kernel_matches_public_step_and_reward_functions(parallel_d_safe):
    snap = scene()
    snap = dataclasses.replace(snap, params=apply_overrides(
        snap.params, {"parallel_lane_d_safe": parallel_d_safe}))
    slots = np.array([snap.slot(a) for a in snap.agents], dtype=np.int64)
    assert slots.size == 4
    rng = np.random.default_rng(1)
    a_max = snap.params.dynamics.a_max
    accel = a_max * np.asarray(ACCEL_FRACTIONS)[rng.integers(0, N_ACCEL, size=(6, 4))]
    lc = rng.integers(-1, 2, size=(6, 4))
    base = np.zeros(snap.state.n)
    base_lc = np.zeros(snap.state.n, dtype=np.int64)
    style = np.array([STYLE_WEIGHTS[s] for s in ("normal", "aggressive", "conservative",
                                                  "normal")])
    ev = PayoffEvaluator(GameConfig())
    got = ev._simulate(snap, slots, accel, lc, base, base_lc, style)
    parallel = []
    for p in range(6):
        want = reference_payoffs(snap, slots, accel[p], lc[p], base, base_lc, 10, style,
                                 parallel)
        np.testing.assert_allclose(got[p], want, rtol=1e-10, atol=1e-10)
    assert (len(parallel) > 0) == (parallel_d_safe > 0)  # the option was exercised


def test_collision_is_worse_than_braking():
    # Two CAVs on the outer ring lane, the rear one 13 m behind and 5 m/s faster: braking
    # closes at most 4.2 m of the 8.5 m bumper gap, full throttle hits the leader.
    params = roundabout_env.make_params("case1", noise_model="none")
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=4.0, speed=8.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=17.0, speed=3.0,
          is_cav=True, agent=1)
    slots = np.array([0, 1])
    snap = Snapshot(st.frozen(), params, ("cav_0", "cav_1"), slots, "discrete",
                    np.zeros(st.n, dtype=bool))
    game = PayoffEvaluator(GameConfig()).game(snap)
    actions = list(game.actions[0])
    brake = actions.index(discrete_action(0, 0))
    floor_it = actions.index(discrete_action(4, 0))
    keep = list(game.actions[1]).index(discrete_action(2, 0))
    assert game.table[0, floor_it, keep] < game.table[0, brake, keep] - 5.0
    # The crash stays charged for the rest of the horizon (module docstring).
    a_max = params.dynamics.a_max
    for a0 in (brake, floor_it):
        accel = a_max * np.array([ACCEL_FRACTIONS[game.actions[0][a0] % N_ACCEL], 0.0])
        want = reference_payoffs(snap, slots, accel, np.zeros(2, dtype=np.int64), np.zeros(2),
                                 np.zeros(2, dtype=np.int64), 10, np.ones((2, 3)))
        np.testing.assert_allclose(game.table[:, a0, keep], want, rtol=1e-10, atol=1e-10)
    crash = reference_payoffs(snap, slots, np.array([a_max, 0.0]), np.zeros(2, dtype=np.int64),
                              np.zeros(2), np.zeros(2, dtype=np.int64), 10, np.ones((2, 3)))
    assert crash[0] < -5 * params.paper_reward.terminal_penalty


def test_candidate_actions_follow_the_action_mask():
    params = roundabout_env.make_params("case1", noise_model="none")
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=10.0, speed=5.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=1, arm_out=3, lane=0, s=60.0, speed=5.0,
          is_cav=True, agent=1)
    snap = Snapshot(st.frozen(), params, ("cav_0", "cav_1"), np.array([0, 1]), "discrete",
                    np.zeros(st.n, dtype=bool))
    entry, ring = candidate_actions(snap, np.array([0, 1]))
    assert entry.tolist() == [discrete_action(k, 0) for k in range(N_ACCEL)]
    # Inner ring lane, nobody near: keep lane or move outward, never inward.
    assert ring.tolist() == [discrete_action(k, d) for d in (0, 1) for k in range(N_ACCEL)]


def test_pairwise_decomposition_is_exact_when_at_most_one_other_player_deviates():
    snap = scene()
    full = PayoffEvaluator(GameConfig(max_full_profiles=10**6)).game(snap)
    dec = PayoffEvaluator(GameConfig(max_full_profiles=1)).game(snap)
    assert full.exact and not dec.exact
    assert dec.n_rollouts == sum(a * b for a, b in itertools.combinations(
        full.table.shape[1:], 2))
    nominal = tuple(full.nominal)
    n = len(nominal)
    checked = 0
    for i in range(n):
        for prof in itertools.product(*[range(s) for s in full.table.shape[1:]]):
            if sum(prof[j] != nominal[j] for j in range(n) if j != i) <= 1:
                assert dec.table[(i, *prof)] == pytest.approx(full.table[(i, *prof)],
                                                              abs=1e-9)
                checked += 1
    assert checked > 100


def test_nominal_action_is_the_rule_based_reference():
    snap = scene()
    game = PayoffEvaluator(GameConfig()).game(snap)
    ref = IdmPlanner().act({}, snap)
    for k, agent in enumerate(game.agents):
        assert game.actions[k][game.nominal[k]] == ref[agent]


def test_style_weights_scale_the_components():
    snap = scene()
    slots = np.array([snap.slot(a) for a in snap.agents], dtype=np.int64)
    ev = PayoffEvaluator(GameConfig())
    accel = np.zeros((1, 4))
    lc = np.zeros((1, 4), dtype=np.int64)
    base = np.zeros(snap.state.n)
    base_lc = np.zeros(snap.state.n, dtype=np.int64)
    # Linear in the weights: the unit weight vectors give the three groups.
    parts = [ev._simulate(snap, slots, accel, lc, base, base_lc, np.tile(e, (4, 1)))[0]
             for e in np.eye(3)]
    for style in STYLE_WEIGHTS.values():
        got = ev._simulate(snap, slots, accel, lc, base, base_lc, np.tile(style, (4, 1)))[0]
        np.testing.assert_allclose(got, sum(w * p for w, p in zip(style, parts, strict=True)),
                                   rtol=1e-12, atol=1e-12)


def test_continuous_equivalent():
    snap = scene()
    agent = snap.agents[0]
    f = snap.state.f[:, snap.slot(agent)]
    got = continuous_equivalent(snap.state, snap.params, snap.slot(agent), discrete_action(4, 1))
    want = [snap.params.dynamics.a_max, lane_keeper(f[F_E], f[F_PHI], f[F_V],
                                                    snap.params.kernel), 1.0]
    np.testing.assert_allclose(got, want, rtol=1e-6)
    with pytest.raises(ValueError, match="outside"):
        continuous_equivalent(snap.state, snap.params, snap.slot(agent), 15)


def test_config_validation():
    with pytest.raises(ValueError, match="horizon"):
        GameConfig(horizon=0)
    with pytest.raises(ValueError, match="styles"):
        GameConfig(styles=("reckless",))
    with pytest.raises(ValueError, match="discount"):
        GameConfig(discount=1.5)
    with pytest.raises(ValueError, match=r"unknown GameConfig keys \['horizn'\]"):
        make_config(GameConfig, {"horizn": 3})


def test_game_needs_live_agents():
    snap = scene()
    empty = Snapshot(snap.state, snap.params, (), snap.agent_slots, "discrete",
                     snap.indicators)
    with pytest.raises(ValueError, match="no live agent"):
        PayoffEvaluator(GameConfig()).game(empty)



def test_pruning_keeps_the_best_single_actions_and_the_nominal():
    snap = scene()
    ev = PayoffEvaluator(GameConfig(max_table_profiles=16))
    game = ev.game(snap)
    full = PayoffEvaluator(GameConfig()).game(snap)
    assert game.pruned and not full.pruned
    assert game.table.shape == (4, 2, 2, 2, 2)
    slots = game.slots
    a_max = snap.params.dynamics.a_max
    base = np.zeros(snap.state.n)
    base_lc = np.zeros(snap.state.n, dtype=np.int64)
    for k in range(4):
        nom = int(full.actions[k][full.nominal[k]])
        base[slots[k]] = a_max * ACCEL_FRACTIONS[nom % N_ACCEL]
        base_lc[slots[k]] = nom // N_ACCEL - 1
    for k in range(4):
        kept = list(game.actions[k])
        nom = int(full.actions[k][full.nominal[k]])
        assert int(game.actions[k][game.nominal[k]]) == nom
        cands = full.actions[k]
        accel = a_max * np.asarray(ACCEL_FRACTIONS)[cands % N_ACCEL][:, None]
        lc = (cands // N_ACCEL - 1)[:, None]
        pay = ev._simulate(snap, slots[k:k + 1], accel, lc, base, base_lc,
                           np.ones((1, 3)))[:, 0]
        others = [p for a, p in zip(cands, pay, strict=True) if a not in kept]
        best_kept = max(p for a, p in zip(cands, pay, strict=True) if a in kept and a != nom)
        assert best_kept >= max(others)
