import dataclasses

import numpy as np
import pytest
from conftest import collides_when_held, place

import planners
import roundabout_env
from planners.mcts import FIXED_RISK_OVERRIDES, MctsConfig, MctsPlanner
from planners.rollout import (
    N_ACCEL,
    N_VALUE_CFG,
    horizon_value,
    no_draws,
    nominal_step,
    passes_refused_gap,
    rollout,
    yield_refusals,
)
from planners.search import (
    C_V_DES,
    agent_parts,
    candidate_count,
    held_risk,
    held_risks,
    least_risky,
    loses_exit,
    reference_action,
    soft_first,
    step_value,
)
from planners.tree import (
    FORCED,
    HARD,
    SAFE,
    T_ACTION,
    T_BASE,
    T_FLAGS,
    T_GIVEN_UP,
    T_LEVEL,
    T_N_CAND,
    T_PARENT,
    T_VISITS,
    TERMINAL,
    UNVALUED,
)
from roundabout_env.actions import fill_controls
from roundabout_env.config import apply_overrides
from roundabout_env.dynamics import Controls, step, update_pose
from roundabout_env.env import Snapshot
from roundabout_env.episode import run_episode
from roundabout_env.geometry import ENTRY_ARC, ENTRY_LINE, RING, SEG_LEN, seg_id
from roundabout_env.kernel_params import P_DT
from roundabout_env.safety import assess
from roundabout_env.scenarios import make_params
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_COMMIT_AGE,
    F_PHI,
    F_S,
    F_V,
    I_COMMITTED,
    I_IS_CAV,
    I_STAGE,
    I_STATUS,
    WorldState,
)


def snapshot_of(state: WorldState, params, n_agents: int = 1) -> Snapshot:
    slots = np.arange(n_agents, dtype=np.int64)
    agents = tuple(f"cav_{k}" for k in range(n_agents)
                   if state.i[I_STATUS, k] == ACTIVE)
    return Snapshot(state.frozen(), params, agents, slots, "discrete",
                    np.zeros(state.n, dtype=bool))


def accel_level(action: int) -> int:
    return action % 5


def yield_scene(params, ring_speed=7.0, gap=20.0, to_yield=5.0, speed=4.0):
    """CAV on the right entry lane of arm 0, ``to_yield`` metres before the yield line at
    ``speed``; an HDV on the outer ring lane ``gap`` metres upstream of the merge point of
    that entry at ``ring_speed`` (the entry arc is 15 m long: both would meet there)."""
    geo = params.geometry
    el = seg_id(ENTRY_LINE, 0, 1)
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=1, lane=1,
          s=geo.seg[el, SEG_LEN] - to_yield, speed=speed, is_cav=True, agent=0)
    s_merge = 24.0 * geo.merge_theta[0, 1]
    place(st, 1, params, stage=RING, arm_in=3, arm_out=2, lane=1, s=s_merge - gap,
          speed=ring_speed, is_cav=False)
    return st


def drive(state, params, planner, steps, n_agents=1):
    """Closed loop on the core: the planner's actions for the CAVs in slots ``0 ..
    n_agents - 1`` (agent ``cav_k`` in slot ``k``), the world's own HDVs."""
    rng = np.random.default_rng(0)
    history = [state]
    for _ in range(steps):
        snap = snapshot_of(state, params, n_agents)
        if not snap.agents:
            break
        controls = Controls.idle(state.n)
        for agent, action in planner.act({}, snap).items():
            fill_controls(controls, int(agent.split("_")[1]), action, "discrete", params)
        state = step(state, controls, params, rng)
        history.append(state)
    return history


@pytest.fixture(scope="module")
def single():
    return make_params("single", noise_model="none")


@pytest.mark.parametrize("mode", ["joint", "decoupled"])
def test_yields_to_a_fast_circulating_vehicle(single, mode):
    st = yield_scene(single)
    planner = planners.make("mcts-d8", iterations=150, mode=mode)
    planner.reset(0)
    history = drive(st, single, planner, 40)
    s_merge = 24.0 * single.geometry.merge_theta[0, 1]
    entered = False
    for world in history:
        assert world.i[I_STATUS, 0] != COLLIDED
        if world.i[I_STAGE, 0] == RING:
            # Entered only once the circulating vehicle was past the merge point.
            assert world.f[F_S, 1] > s_merge + single.vehicle.length
            entered = True
            break
    assert entered
    before_line = [w.f[F_V, 0] for w in history if w.i[I_STAGE, 0] == ENTRY_LINE]
    assert min(before_line) < 3.5  # it braked (from 4 m/s) to let the vehicle pass


def test_the_yield_rule_holds_past_the_point_of_no_return(single):
    """Hand-computed: the world's step moves a car ``v dt`` before it brakes, so at the
    action set's 3 m/s^2 it stops in about ``v^2 / 6 + v 0.2 / 2``: 5 m before the line it
    can stop from below 5.19 m/s. A refused gap and that speed or more break the rule."""
    geo = single.geometry
    dt = single.dynamics.dt
    assert dt == 0.2
    st = yield_scene(single, to_yield=5.0, speed=5.0)
    assert not passes_refused_gap(1, st.f, st.i, geo.seg, 0, 3.0, dt)  # 4.17 + 0.50 m
    st.f[F_V, 0] = 5.3  # 4.68 m by v^2 / 6 alone, the rule before 2026-12-24
    assert passes_refused_gap(1, st.f, st.i, geo.seg, 0, 3.0, dt)  # 4.68 + 0.53 m
    assert not passes_refused_gap(0, st.f, st.i, geo.seg, 0, 3.0, dt)  # the gap was accepted
    assert not passes_refused_gap(1, st.f, st.i, geo.seg, 1, 3.0, dt)  # outer ring: no yield
    st.f[F_V, 0] = 0.0
    st.i[I_COMMITTED, 0] = 1
    assert passes_refused_gap(1, st.f, st.i, geo.seg, 0, 3.0, dt)  # committed to the refused gap


@pytest.mark.parametrize("speed", np.arange(4.0, 5.8, 0.05))
def test_the_point_of_no_return_is_where_the_world_can_no_longer_stop(single, speed):
    """5 m before the line, the rule holds a CAV at ``speed`` past its point of no return
    exactly when braking at 3 m/s^2 in the world no longer stops its centre short of it."""
    geo = single.geometry
    line = geo.seg[seg_id(ENTRY_LINE, 0, 1), SEG_LEN]
    st = yield_scene(single, to_yield=5.0, speed=float(speed))
    passed = passes_refused_gap(1, st.f, st.i, geo.seg, 0, 3.0, single.dynamics.dt)
    controls = Controls.idle(st.n)
    controls.accel[0] = -3.0
    rng = np.random.default_rng(0)
    while st.f[F_V, 0] > 0.0 and st.i[I_STAGE, 0] == ENTRY_LINE:
        st = step(st, controls, single, rng)
    stopped_short = st.i[I_STAGE, 0] == ENTRY_LINE and st.f[F_S, 0] < line
    assert passed == (not stopped_short)


def test_no_safe_node_passes_a_refused_gap(single):
    """Every SAFE node's agent, where its gap was refused at the step's start, is still able
    to stop short of the yield line after the step (search.expand's yield rule)."""
    st = yield_scene(single, to_yield=7.0, speed=5.5)
    geo = single.geometry
    refused = np.zeros(st.n, dtype=np.int64)
    yield_refusals(st.f, st.i, geo.seg, geo.merge_theta, geo.diverge_theta, geo.conflicts,
                   geo.ring_radius, MctsPlanner()._view(single).kp_nominal, refused)
    assert refused[0] == 1  # the scene's gap is refused
    planner = planners.make("mcts-d8", iterations=200)
    planner.reset(0)
    planner.act({}, snapshot_of(st, single))
    tree = planner.last_tree
    ints, brake = tree.ints, 3.0
    line = geo.seg[seg_id(ENTRY_LINE, 0, 1), SEG_LEN]
    checked = hard = 0
    for c in range(1, tree.n_nodes):
        parent = ints[T_PARENT, c]
        base = ints[T_BASE, parent]
        if ints[T_FLAGS, c] & SAFE and tree.refused[base, 0] == 1 and \
                tree.si[base][I_STATUS, 0] == ACTIVE:
            assert tree.si[c][I_COMMITTED, 0] == 0 and tree.si[c][I_STAGE, 0] == ENTRY_LINE
            v = tree.sf[c][F_V, 0]
            assert v ** 2 / (2.0 * brake) + 0.5 * v * single.dynamics.dt < \
                line - tree.sf[c][F_S, 0]
            checked += 1
        if tree.si[base][I_STATUS, 0] == ACTIVE and ints[T_GIVEN_UP, parent] & 1 == 0:
            # HARD marks exactly the validated steps that pass a refused gap (or crash).
            passes = passes_refused_gap(tree.refused[base, 0], tree.sf[c], tree.si[c], geo.seg,
                                        0, brake, single.dynamics.dt) or \
                tree.si[c][I_STATUS, 0] == COLLIDED
            assert bool(ints[T_FLAGS, c] & HARD) == passes
            hard += passes
    pruned_accel = [c for c in range(1, tree.n_nodes) if ints[T_PARENT, c] == 0
                    and not ints[T_FLAGS, c] & SAFE and accel_level(ints[T_ACTION, c]) >= 3]
    assert checked > 10 and pruned_accel and hard > 0


def test_the_fallback_avoids_hard_candidates_while_it_has_others():
    """An agent with no safe action weighs crashes and refused gaps passed last."""
    risks = np.array([0.9, 2.0, 0.1])
    soft = soft_first(risks, np.array([0, 0, HARD]))
    assert np.array_equal(soft, [0.9, 2.0, np.inf]) and least_risky(soft) == 0
    every = soft_first(risks, np.array([HARD, HARD, HARD]))
    assert np.array_equal(every, risks) and least_risky(every) == 2


def fallback_scenes():
    """Every 6th decision of ``mcts-d8`` (40 iterations) in 60 steps of a crowded scene (8
    CAVs, 4 HDVs): its tree, its ``[A]`` CAV slots, ``held_risk``'s arguments from ``sf`` to
    the window ``d_max = 8``, and ``[A]`` earlier actions, all -1 (the default)."""
    env = roundabout_env.parallel_env("penetration", n_cav=8, n_hdv=4, hdv_on_ring=2)
    obs, _ = env.reset(seed=1)
    planner = planners.make("mcts-d8", iterations=40)
    planner.reset(0)
    for step_no in range(60):
        snap = env.snapshot()
        actions = planner.act(obs, snap)
        obs, *_ = env.step(actions)
        if step_no % 6 or not env.agents:
            continue
        tree, view = planner.last_tree, planner._world
        slots = np.array([snap.slot(a) for a in snap.agents], dtype=np.int64)
        common = (tree.sf, tree.si, tree.st, tree.default, *view.geo, view.kp_nominal,
                  view.sp, view.horizon, view.levels, slots, 8)
        yield tree, slots, common, np.full(slots.size, -1, dtype=np.int64)


def test_held_risks_choose_as_the_full_scores_do():
    """held_risks (skipping HARD candidates, stopping a candidate above the bound) makes the
    fallback's choice and bound of the full held_risk scores, whatever order it scores
    them in; the scores it keeps are the full ones; and it does stop some."""
    rng = np.random.default_rng(0)
    cut = cases = 0
    for tree, slots, common, path in fallback_scenes():
        for k in range(min(slots.size, 3)):
            cand = tree.cand[0, :tree.ints[T_N_CAND, 0]] if k == 0 else np.arange(5, 10)
            full = np.array([held_risk(0, k, a, path, *common, 8, np.inf) for a in cand])
            for hard in (np.zeros(cand.size, bool), np.arange(cand.size) < 2,
                         np.ones(cand.size, bool)):
                flags = np.where(hard, HARD, 0)
                for hint in (np.zeros(cand.size), -np.arange(cand.size),
                             rng.random(cand.size)):
                    risks = held_risks(0, k, cand, hard, hint, path, *common, 8)
                    kept = np.isfinite(risks)
                    assert np.array_equal(risks[kept], full[kept])
                    assert least_risky(risks) == least_risky(soft_first(full, flags))
                    assert risks.min() == soft_first(full, flags).min()
                    cut += int((~kept & ~(hard & ~hard.all())).sum())
                    cases += 1
    assert cases > 50 and cut > 0


def test_a_one_step_hold_scores_the_default_action_as_the_default_policy():
    """With each candidate held for one step and the default policy after (the ``-cl``
    variants' ``fallback_hold_steps=1``), the default action's score is the default
    policy's over the whole window, to the bit; held over the window it is not, wherever the
    default action changes within it."""
    cases = held_differs = 0
    for tree, slots, common, path in fallback_scenes():
        for k in range(min(slots.size, 3)):
            own = reference_action(tree.default[0, slots[k]])
            policy = held_risk(0, k, -1, path, *common, 8, np.inf)
            assert held_risk(0, k, own, path, *common, 1, np.inf) == policy
            held_differs += held_risk(0, k, own, path, *common, 8, np.inf) != policy
            cases += 1
    assert cases > 20 and held_differs > 0


def test_accelerates_on_a_free_road(single):
    geo = single.geometry
    st = WorldState.empty(1)
    place(st, 0, single, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1,
          s=geo.seg[seg_id(ENTRY_LINE, 0, 1), SEG_LEN] - 40.0, speed=2.0, is_cav=True,
          agent=0)
    planner = planners.make("mcts-d8", iterations=100)
    planner.reset(0)
    assert accel_level(planner.act({}, snapshot_of(st, single))["cav_0"]) >= 3
    history = drive(st, single, planner, 25)
    assert history[-1].f[F_V, 0] > 4.5  # from 2 m/s towards v_des = 6 m/s in 5 s


def test_never_chooses_a_colliding_action_while_a_safe_one_exists(single):
    geo = single.geometry
    el = seg_id(ENTRY_LINE, 0, 1)
    st = WorldState.empty(2)
    place(st, 0, single, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=10.0, speed=6.0,
          is_cav=True, agent=0)
    place(st, 1, single, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=22.0, speed=0.0,
          is_cav=False)
    assert geo.seg[el, SEG_LEN] > 30.0
    colliding = {a for a in range(15) if collides_when_held(st, single, a, 8)}
    assert colliding and len(colliding) < 15
    for seed, mode in ((0, "joint"), (1, "joint"), (2, "joint"), (0, "decoupled")):
        planner = planners.make("mcts-d8", iterations=60, mode=mode)
        planner.reset(seed)
        assert planner.act({}, snapshot_of(st, single))["cav_0"] not in colliding


def test_no_candidate_lane_change_takes_the_cav_past_its_exit(single):
    geo = single.geometry
    r0 = geo.ring_radius[0]
    out = np.empty(15, dtype=np.int64)

    def candidates(lane, theta):
        """Lane changes (``delta``) among the candidates of a lone CAV bound for arm 2."""
        st = WorldState.empty(1)
        place(st, 0, single, stage=RING, arm_in=0, arm_out=2, lane=lane,
              s=theta * geo.ring_radius[lane], speed=6.0, is_cav=True, agent=0)
        n = candidate_count(0, 0, st.f[None], st.i[None], np.full((1, 1), 7),
                            geo.diverge_theta, geo.ring_radius, single.kernel, out)
        return {int(a) // N_ACCEL - 1 for a in out[:n]} - {0}

    inner, outer = geo.diverge_theta[2, 0], geo.diverge_theta[2, 1]
    assert outer < inner  # the outer lane's exit arc leaves first
    assert candidates(0, outer - 0.3) == {1}  # its exit still ahead in the outer lane
    assert candidates(0, 0.5 * (inner + outer)) == set()  # past it: once more round
    assert candidates(1, outer - 0.01) == {-1}  # the inner lane's exit is further on
    st = WorldState.empty(1)
    place(st, 0, single, stage=RING, arm_in=0, arm_out=2, lane=0, s=(outer + 0.01) * r0,
          speed=6.0, is_cav=True, agent=0)
    assert loses_exit(st.f, st.i, geo.diverge_theta, geo.ring_radius, 0, 1)
    assert not loses_exit(st.f, st.i, geo.diverge_theta, geo.ring_radius, 0, -1)  # no lane


def _check_tree(tree, d_max=8):
    max_level = d_max * tree.reward.shape[1]
    n = tree.n_nodes
    ints, floats = tree.ints, tree.floats
    for node in range(n):
        kids = tree.node_children(node)
        flags = int(ints[T_FLAGS, node])
        if node and not flags & (SAFE | FORCED):
            # Pruned for its agent: never selected, so never visited, never expanded.
            assert floats[T_VISITS, node] == 0
            assert kids.size == 0
            continue
        total = floats[T_VISITS, kids].sum() if kids.size else 0.0
        n_node = floats[T_VISITS, node]
        if node == 0:
            assert n_node == total == tree.counts[3]  # every backed-up iteration
        elif n_node == 0:
            assert total == 0  # expanded by the decision walk, after the search
        elif flags & TERMINAL or ints[T_LEVEL, node] >= max_level:
            assert kids.size == 0  # a leaf of the horizon, revisited without expansion
        else:
            assert n_node == total + 1.0  # its own expansion, then one per pass
        for c in kids:
            assert ints[T_PARENT, c] == node
        actions = ints[T_ACTION, kids]
        assert len(set(actions.tolist())) == kids.size  # each action expanded once


def test_pruned_nodes_never_selected_and_visits_sum():
    env = roundabout_env.parallel_env("case2")
    obs, _ = env.reset(seed=4)
    planner = planners.make("mcts-d8", iterations=300)
    planner.reset(0)
    pruned = 0
    for _ in range(40):
        if not env.agents:
            break
        actions = planner.act(obs, env.snapshot())
        tree = planner.last_tree
        _check_tree(tree)
        assert tree.counts[3] <= planner.last_stats["iterations"]
        pruned += planner.last_stats["pruned_share"] > 0
        obs, *_ = env.step(actions)
    st = yield_scene(make_params("single", noise_model="none"))
    planner.act({}, snapshot_of(st, make_params("single", noise_model="none")))
    _check_tree(planner.last_tree)
    assert planner.last_stats["pruned_share"] > 0


def test_every_node_holds_its_own_step_and_assessment():
    """Default-action children below the first agent take their parent's state, step values
    and assessment parts (search.expand); each node's must equal a fresh step and assessment
    of its path's actions, bit for bit, and the shortcut must have been taken. A child
    pruned at expansion (UNVALUED) holds only its own agent's parts; one forced later holds
    all of them (search.value_node)."""
    env = roundabout_env.parallel_env("case2")
    obs, _ = env.reset(seed=3)
    planner = planners.make("mcts-d8", iterations=120)
    planner.reset(0)
    for _ in range(12):
        actions = planner.act(obs, env.snapshot())
        obs, *_ = env.step(actions)
    snap = env.snapshot()
    planner.act(obs, snap)
    tree, view = planner.last_tree, planner._world
    slots = np.array([snap.slot(a) for a in snap.agents], dtype=np.int64)
    n_agents = slots.size
    assert n_agents >= 2
    wt = ((snap.state.i[I_IS_CAV] == 1) & (snap.state.i[I_STATUS] == ACTIVE)).astype(float)
    ints = tree.ints
    shared = checked = unvalued = forced = 0
    for c in range(1, tree.n_nodes):
        k = (ints[T_LEVEL, c] - 1) % n_agents
        base = ints[T_BASE, ints[T_PARENT, c]]
        path = np.full(n_agents, -1, dtype=np.int64)
        node = c
        for a in range(k, -1, -1):
            path[a] = ints[T_ACTION, node]
            node = ints[T_PARENT, node]
        f, i = tree.sf[base].copy(), tree.si[base].copy()
        nominal_step(f, i, tree.st[base], tree.default[base], slots, path, *view.geo,
                     view.kp_nominal, view.levels)
        values, idx, out, veh = step_value(
            tree.sf[base], tree.si[base], f, i, tree.st[base] + view.kp_nominal[P_DT],
            *view.geo, view.kp_nominal, view.sp, view.horizon, view.w, view.cfg[C_V_DES],
            slots, wt, view.credit)
        parts = np.empty((n_agents, 2))
        agent_parts(idx, out, veh, slots, parts)
        if ints[T_FLAGS, c] & UNVALUED:
            assert not ints[T_FLAGS, c] & (SAFE | FORCED)
            assert np.array_equal(tree.parts[c, k], parts[k], equal_nan=True)
            unvalued += 1
        else:
            assert np.array_equal(tree.reward[c], values)
            assert np.array_equal(tree.parts[c], parts, equal_nan=True)
            given_up = (ints[T_GIVEN_UP, ints[T_PARENT, c]] >> k) & 1
            forced += bool(ints[T_FLAGS, c] & FORCED) and not given_up  # valued when forced
        if k < n_agents - 1:  # a step-closing node's state has had its rules applied
            assert np.array_equal(tree.sf[c], f) and np.array_equal(tree.si[c], i)
        shared += k > 0 and path[k] == tree.default[base, slots[k]]
        checked += 1
    assert checked > 50 and shared > 10 and unvalued > 0 and forced > 0


@pytest.mark.parametrize(("name", "mode"), [("mcts-d8", "joint"), ("mcts-baseline", "joint"),
                                            ("mcts-d8", "decoupled")])
def test_same_seed_same_actions(name, mode):
    runs = []
    for _ in range(2):
        env = roundabout_env.parallel_env("case2")
        obs, _ = env.reset(seed=2)
        planner = planners.make(name, iterations=40, mode=mode)
        planner.reset(7)
        actions = []
        for _ in range(15):
            a = planner.act(obs, env.snapshot())
            actions.append(a)
            obs, *_ = env.step(a)
        runs.append(actions)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("mode", ["joint", "decoupled", "decentralised"])
@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_one_iteration_gives_a_valid_action_for_every_live_agent(mode, action_type):
    env = roundabout_env.parallel_env("case2", action_type=action_type)
    obs, _ = env.reset(seed=0)
    planner = MctsPlanner(iterations=1, mode=mode)
    planner.reset(0)
    for _ in range(5):
        actions = planner.act(obs, env.snapshot())
        assert set(actions) == set(env.agents)
        for agent, action in actions.items():
            x = np.asarray(action, dtype=np.float32) if action_type == "continuous" else action
            assert env.action_space(agent).contains(x)
        obs, *_ = env.step(actions)


def test_time_budget_stops_the_search():
    env = roundabout_env.parallel_env("case2")
    obs, _ = env.reset(seed=0)
    planner = MctsPlanner(iterations=100000, time_budget_s=0.02)
    planner.act(obs, env.snapshot())  # compile
    planner.act(obs, env.snapshot())
    assert 1 <= planner.last_stats["iterations"] < 100000


def test_variants_are_configs():
    d8, d3, base = (planners.make(n) for n in ("mcts-d8", "mcts-d3", "mcts-baseline"))
    assert (d8.config.d_max, d3.config.d_max, base.config.d_max) == (8, 3, 8)
    assert d8.config.risk_model == "adaptive" and base.config.risk_model == "fixed"
    assert not base.config.rollout_noise
    assert {d8.name, d3.name, base.name} == {"mcts-d8", "mcts-d3", "mcts-baseline"}
    assert planners.make("mcts-d8", iterations=7).config.iterations == 7
    cl, hv_cl = planners.make("mcts-d8-cl"), planners.make("mcts-d8-hv-cl")
    assert cl.config == dataclasses.replace(d8.config, fallback_hold_steps=1)
    assert hv_cl.config == dataclasses.replace(planners.make("mcts-d8-hv").config,
                                               fallback_hold_steps=1)


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match=r"unknown MctsConfig field.*'budget'"):
        MctsPlanner(budget=3)
    with pytest.raises(ValueError, match="d_max must be >= 1"):
        MctsConfig(d_max=0)
    with pytest.raises(ValueError, match="mode must be one of"):
        MctsConfig(mode="central")
    with pytest.raises(ValueError, match="horizon_value must be >= 0"):
        MctsConfig(horizon_value=-1.0)
    with pytest.raises(ValueError, match="0 unless gamma < 1"):
        MctsConfig(horizon_value=1.0, gamma=1.0)
    with pytest.raises(ValueError, match="fallback_steps must be >= 1"):
        MctsConfig(fallback_steps=0)
    with pytest.raises(ValueError, match="fallback_hold_steps must be >= 1"):
        MctsConfig(fallback_hold_steps=0)
    with pytest.raises(ValueError, match="standoff_s must be > 0"):
        MctsConfig(standoff_s=0.0)
    with pytest.raises(ValueError, match="None in the decoupled mode"):
        MctsConfig(standoff_s=3.0, mode="decoupled")


def standoff(params):
    """Two stopped CAVs of Case 2 seed 0, episode 36 (``mcts-d8-hv`` before
    ``fallback_steps``): cav_0 on the inner ring lane, halfway through a lane change, and
    cav_1 committed on arm 0's left entry arc beside it, 7.5 m away."""
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=3, arm_out=1, lane=0, s=128.5, speed=0.0,
          is_cav=True, agent=0, e=1.16)
    st.f[F_PHI, 0] = 0.35
    update_pose(st.f, st.i, params.geometry.seg, 0)
    place(st, 1, params, stage=ENTRY_ARC, arm_in=0, arm_out=3, lane=0, s=2.19, speed=0.0,
          is_cav=True, agent=1)
    st.i[I_COMMITTED, 1] = 1
    st.f[F_COMMIT_AGE, 1] = 12.8
    return st


def test_a_fallback_window_past_the_horizon_ends_a_standoff():
    """Each CAV of the standoff is at risk (no safe action) and least at risk standing still
    over the 8-step horizon, so with the default window they stand for ever; over 16 steps
    cav_0 is seen clearing cav_1's zone, both drive off and nobody collides."""
    params = make_params("case2", noise_model="none")
    ends = {}
    for steps in (None, 16):
        planner = planners.make("mcts-d8-hv", fallback_steps=steps)
        planner.reset(0)
        ends[steps] = drive(standoff(params), params, planner, 60, n_agents=2)[-1]
    stuck, freed = ends[None], ends[16]
    assert np.array_equal(stuck.i[I_STAGE], [RING, ENTRY_ARC]) and np.all(stuck.f[F_V] < 0.1)
    assert np.all(freed.i[I_STAGE] > [RING, ENTRY_ARC]) and np.all(freed.f[F_V] > 3.0)
    assert not np.any(freed.i[I_STATUS] == COLLIDED)


def test_the_planner_reports_its_agents_without_a_safe_action():
    """In the standoff above neither CAV has a safe action at the first decision (each is in
    the other's zone), and ``last_stats`` says so (the benchmark's ``forced_share``); a lone
    CAV far from anyone has one."""
    params = make_params("case2", noise_model="none")
    planner = planners.make("mcts-d8")
    planner.reset(0)
    planner.act({}, snapshot_of(standoff(params), params, 2))
    assert planner.last_stats["agents"] == 2.0
    assert planner.last_stats["forced_agents"] == 2.0
    assert planner.last_safe == {"cav_0": False, "cav_1": False}
    single = make_params("single", noise_model="none")
    alone = WorldState.empty(1)
    place(alone, 0, single, stage=RING, arm_in=0, arm_out=2, lane=1, s=5.0, speed=5.0,
          is_cav=True, agent=0)
    planner.act({}, snapshot_of(alone, single, 1))
    assert planner.last_stats["agents"] == 1.0
    assert planner.last_stats["forced_agents"] == 0.0
    assert planner.last_safe == {"cav_0": True}


def test_a_cav_standing_without_a_safe_action_takes_its_default_after_standoff_s():
    """The standoff above with the default fallback window: after standing for
    ``standoff_s`` each CAV takes its default action (the priority rules'), so they drive
    off in turn, without a collision."""
    params = make_params("case2", noise_model="none")
    planner = planners.make("mcts-d8-hv", fallback_steps=None, standoff_s=3.0)
    planner.reset(0)
    history = drive(standoff(params), params, planner, 60, n_agents=2)
    patience = round(3.0 / params.dynamics.dt)
    assert all(np.all(w.f[F_V] < 0.1) for w in history[:patience])
    end = history[-1]
    assert np.all(end.i[I_STAGE] > [RING, ENTRY_ARC]) and np.all(end.f[F_V] > 3.0)
    assert not any(np.any(w.i[I_STATUS] == COLLIDED) for w in history)


def test_horizon_value_hand_values():
    """-weight w_v (v - v_des)^2 / (1 - gamma) per planned CAV on the road, 0 off it; a
    rollout of no step is exactly it, and 0 weight adds nothing."""
    params = make_params("case2")
    st = WorldState.empty(3)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=5.0, speed=4.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=1, arm_out=3, lane=0, s=40.0, speed=6.5,
          is_cav=True, agent=1)
    place(st, 2, params, stage=RING, arm_in=2, arm_out=0, lane=1, s=80.0, speed=3.0,
          is_cav=True, agent=2)
    st.i[I_STATUS, 2] = EXITED
    w = params.paper_reward.vector
    slots = np.array([0, 1, 2])
    hv = horizon_value(st.f, st.i, slots, w, 6.0, 0.95, 2.0)
    w_v = params.paper_reward.w_v
    assert np.allclose(hv, [-2.0 * w_v * 4.0 / 0.05, -2.0 * w_v * 0.25 / 0.05, 0.0])
    geo = params.geometry.kernel_arrays
    vc = np.zeros(N_VALUE_CFG)
    args = (st.f, st.i, 0.0, 0, np.zeros((1, 2, 3)), no_draws(1, 3)[0], *geo, params.kernel,
            w, 6.0, np.ones(3), 0.95, slots, vc)
    assert np.array_equal(rollout(*args, 2.0), hv)
    assert np.array_equal(rollout(*args, 0.0), np.zeros(3))


def test_horizon_value_changes_the_decisions():
    """mcts-d8-hv is another planner than mcts-d8 on Case 2 (a leaf value that matters)."""
    env = roundabout_env.parallel_env("case2")
    obs, _ = env.reset(seed=2)
    plain = planners.make("mcts-d8", iterations=60)
    valued = planners.make("mcts-d8-hv", iterations=60)
    plain.reset(0)
    valued.reset(0)
    differ = 0
    for _ in range(40):
        if not env.agents:
            break
        snap = env.snapshot()
        a, b = plain.act(obs, snap), valued.act(obs, snap)
        differ += a != b
        obs, *_ = env.step(a)
    assert differ > 0


def test_case2_episode_reaches_the_exits_without_collision():
    result = run_episode("case2", planners.make("mcts-d8"), seed=11)
    m = result.metrics
    assert m["collisions"]["total"] == 0
    assert m["cav_exit_share"] == 1.0


def test_baseline_safe_distance_is_d_min():
    """The paper's Baseline (``risk_model="fixed"``): ``d_safe = d_min`` for every pair."""
    params = make_params("case2")
    base = apply_overrides(params, dict(FIXED_RISK_OVERRIDES))
    st = WorldState.empty(4)
    # two CAVs following on the outer ring lane at equal speed, one beside them on the inner
    # lane, an HDV slower behind: every factor of the adaptive d_safe is > 1 for some pair
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=10.0, speed=6.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=17.0, speed=6.0,
          is_cav=True, agent=1)
    place(st, 2, params, stage=RING, arm_in=0, arm_out=3, lane=0, s=12.0, speed=4.0,
          is_cav=True, agent=2)
    place(st, 3, params, stage=RING, arm_in=3, arm_out=1, lane=1, s=2.0, speed=3.0,
          is_cav=False)
    fixed = assess(st, base)
    assert fixed.d_safe.size >= 3
    np.testing.assert_array_equal(fixed.d_safe, base.safety.d_min)
    np.testing.assert_array_equal(fixed.r_temp, 0.0)
    adaptive = assess(st, params)
    assert adaptive.d_safe.min() > params.safety.d_min  # the ring area alone doubles it


def test_credit_methods_are_three_different_planners():
    """The search value is each agent's credit by ``credit_method``: the ablation-reward
    cells plan differently (here on the first state of a Case 2 episode, same search seed)."""
    env = roundabout_env.parallel_env("case2")
    obs, _ = env.reset(seed=0)
    snap = env.snapshot()
    decisions = {}
    for method in ("shapley", "equal", "distance_weighted"):
        params = apply_overrides(snap.params, {"credit_method": method})
        planner = planners.make("mcts-d8")
        planner.reset(0)
        decisions[method] = planner.act(obs, dataclasses.replace(snap, params=params))
    assert len({tuple(sorted(d.items())) for d in decisions.values()}) == 3


def test_a_full_tree_still_gives_every_agent_an_action():
    """The search stops when its part of the tree is full; the decision walk has its own."""
    env = roundabout_env.parallel_env("case2")
    obs, _ = env.reset(seed=1)
    planner = MctsPlanner(iterations=100000, time_budget_s=5.0, max_nodes=3)
    planner.reset(0)
    for _ in range(10):
        actions = planner.act(obs, env.snapshot())
        assert set(actions) == set(env.agents)
        assert planner.last_stats["nodes"] <= 3 + 15 * len(env.agents)
        obs, *_ = env.step(actions)
