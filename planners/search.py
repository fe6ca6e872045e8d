"""The MCTS loop in numba: selection, safety-validated expansion, rollout, backup, decision.

One iteration (:func:`iterate`):

1. Selection from the root by UCB1 over the admissible children (``SAFE`` or ``FORCED``),
   ``Q`` (the node's agent's mean return) normalised by the range of returns seen:
   ``Q~ + e_exp sqrt(ln N_parent / N_child)``. A node is expanded instead when it still has
   candidates and fewer children than progressive widening allows (``ceil(c_pw (N +
   1)^alpha_pw)``), or no admissible child.
2. Expansion (:func:`expand`) of the next candidate action of the node's agent, in prior
   order (the default IDM action first, then the nearest accelerations, lane changes last):
   one ``step_kernel`` step from the node's base state with the actions already fixed in
   this step for the earlier agents, this action for the node's agent and the default
   actions for the later agents, HDVs on their nominal IDM (noise off); then
   ``assess_kernel`` on the new state (a default-action child below a step's first agent
   reaches its parent's state and shares its step and assessment, :func:`expand`). The
   child is ``SAFE`` when its agent passes all of
   ``Q_cc <= Q_th_cc``, ``Q_ch <= Q_th_ch`` and ``d_c2b > c2b_min``, and the step neither
   takes it past a yield point whose gap the simulator's gap acceptance refused at the
   step's start nor leaves it unable to stop short of that point (a project rule: the
   paper's thresholds alone let a CAV force its way into the ring, since the nominal HDVs
   brake for a committed vehicle; ``planners.rollout.passes_refused_gap``).
   An unsafe child is pruned for its agent: never selected, never backed up, and the
   iteration goes on at the same node. The verdict comes first, from the agent's own pairs
   and C2B distance on the child's nominal prediction; only a child that passes gets the
   rest of its assessment and its step values, a pruned one is ``UNVALUED`` until it is
   forced (:func:`value_node`). When every candidate of a node is unsafe, its agent
   has no safe action there: its least risky one (among those that neither crash nor break
   the yield rule, if any: ``HARD``, :func:`soft_first`) is ``FORCED`` (admissible) and the
   search goes on below it for the other agents (:func:`force_in_search`); the agent's own
   choice one look-ahead step earlier on the path is flagged ``DOOMED``. Pruning never crosses from
   one agent to another: a doomed agent does not prune the others' actions.
3. Rollout from the new state to the horizon ``d_max`` steps with every CAV on the default
   policy and the HDVs sampled from the simulator's noise model (``planners.rollout``), their
   drivers and exits those of the iteration's driver draw (the state's own, or a sample of
   the planner's belief, ``planners.belief``).
4. Backup of the discounted returns along the path, one per agent (``[A]``: each agent's
   credit, ``planners.rollout.step_values``); a node adds its own agent's return. The return
   at a node of look-ahead step ``tau`` is ``r_tau + gamma * G_(tau + 1)``.

The decision (:func:`decide`) walks the first ``A`` levels: each agent takes its most
visited admissible child that is not ``DOOMED`` (ties by higher ``Q``, then expansion
order), else its most visited admissible one, else, with all its candidates expanded, the
first safe one, else the least risky one (``FORCED``): "if every action is unsafe, the
least risky one", never no action. In the first look-ahead step risk is judged over the
horizon (:func:`held_risk`): the one-step risk of a close pair favours matching the other
vehicle's speed, which would make a CAV accelerate into a merge it should yield at.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from planners.rollout import (
    N_ACCEL,
    any_scored_active,
    commits_to_refused_gap,
    horizon_value,
    nominal_step,
    passes_refused_gap,
    rollout,
    state_rules,
    step_values,
)
from planners.tree import (
    DOOMED,
    FORCED,
    HARD,
    N_ACTIONS,
    SAFE,
    T_ACTION,
    T_BASE,
    T_FLAGS,
    T_GIVEN_UP,
    T_LEVEL,
    T_N_CAND,
    T_N_CHILDREN,
    T_PARENT,
    T_RISK,
    T_VALUE,
    T_VISITS,
    TERMINAL,
    UNVALUED,
)
from roundabout_env.dynamics import lane_change_mask
from roundabout_env.geometry import ENTRY_ARC, EXIT_ARC, RING
from roundabout_env.hdv import exit_passed
from roundabout_env.kernel_params import P_DT
from roundabout_env.rewards import components_kernel
from roundabout_env.safety.assessment import (
    assess_kernel,
    assess_rest_from_prediction,
    assess_vehicle_from_prediction,
    assess_vehicle_kernel,
)
from roundabout_env.safety.params import S_C2B_MIN
from roundabout_env.safety.prediction import predict_kernel
from roundabout_env.safety.report import N_PAIR_ROWS, ROW_Q, ROW_THRESHOLD
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    I_LANE,
    I_STAGE,
    I_STATUS,
    OFFROAD,
)

# Entries of the search configuration vector ``cfg``.
(C_GAMMA, C_E_EXP, C_C_PW, C_ALPHA_PW, C_D_MAX, C_V_DES, C_HORIZON_VALUE,
 C_FALLBACK_STEPS, C_FALLBACK_HOLD) = range(9)
N_CFG = 9

# Entries of ``counts``.
K_NODES, K_EXPANDED, K_UNSAFE, K_ITERATIONS = range(4)

UNSAFE_RISK = 1e6
"""Risk score of an action whose agent crashes or leaves the road in the step."""
FALLBACK_TOLERANCE = 0.25
"""Relative risk margin within which the fallback prefers the earlier candidate (see
:func:`force_least_risky`)."""


@njit(cache=True)
def reference_action(default: int) -> int:
    """``default``, or keep speed and lane when there is none (``default < 0``)."""
    return default if default >= 0 else N_ACCEL + N_ACCEL // 2


@njit(cache=True)
def order_candidates(mask: np.ndarray, default: int, out: np.ndarray) -> int:
    """Write the allowed actions into ``out`` in prior order; return how many.

    The default action first, then by ``|k - k_default| + 3 |delta - delta_default|`` (``k``
    the acceleration level, ``delta`` the lane change), ties by action index.

    Args:
        mask: ``[15]`` int8, 1 where the action is allowed.
        default: default action index (``-1``: none, keep speed and lane is the reference).
        out: ``[15]`` written.
    """
    ref = reference_action(default)
    k_ref = ref % N_ACCEL
    d_ref = ref // N_ACCEL
    keys = np.empty(N_ACTIONS)
    n = 0
    for a in range(N_ACTIONS):
        if mask[a] == 0 and a != ref:
            continue
        key = abs(a % N_ACCEL - k_ref) + 3.0 * abs(a // N_ACCEL - d_ref)
        j = n
        while j > 0 and keys[j - 1] > key:
            keys[j] = keys[j - 1]
            out[j] = out[j - 1]
            j -= 1
        keys[j] = key
        out[j] = a
        n += 1
    return n


@njit(cache=True)
def loses_exit(fs: np.ndarray, ins: np.ndarray, diverge_theta: np.ndarray,
               ring_radius: np.ndarray, v: int, delta: int) -> bool:
    """Whether changing lane by ``delta`` takes vehicle ``v`` (on the ring) past its exit.

    The vehicle is then past the target lane's diverge point (:func:`exit_passed`): the route
    would go round once more. ``False`` when there is no lane ``delta`` away.
    """
    target = ins[I_LANE, v] + delta
    if target < 0 or target > 1:
        return False
    return exit_passed(fs, ins, ring_radius, diverge_theta, v, target)


@njit(cache=True)
def candidate_count(agent_slot: int, base: int, sf: np.ndarray, si: np.ndarray,
                    default: np.ndarray, diverge_theta: np.ndarray, ring_radius: np.ndarray,
                    kp: np.ndarray, out: np.ndarray) -> int:
    """Candidate actions of ``agent_slot`` in the state of node ``base``, in prior order.

    The lane changes ``LC`` would refuse are left out, and so, on an entry or exit arc (past
    the yield point, before the merge or the crossing), are accelerations above the default
    one: the gap the CAV committed to was judged with the driver model's acceleration, and
    the default keeps its headway to the other stream there (a project rule: without it the
    search closes that headway below the 1 s PET threshold). On the ring a lane change that
    takes the CAV past its exit (:func:`loses_exit`) is left out too: the world keeps a
    CAV's route, so the change would send it round once more, a loss the look-ahead is too
    short to see (a project rule; without it, in Case 2 with ``parallel_lane_d_safe = 1``,
    18 of 400 CAVs drove one loop more than with the default ``d_safe``). An agent no
    longer on the road has one candidate (keep speed and lane).

    Returns:
        How many candidates were written to ``out`` (``[15]``).
    """
    own = default[base, agent_slot]
    if si[base][I_STATUS, agent_slot] != ACTIVE:
        out[0] = reference_action(own)
        return 1
    slots = np.array([agent_slot], dtype=np.int64)
    mask = lane_change_mask(sf[base], si[base], slots, ring_radius, kp, N_ACCEL)[0]
    stage = si[base][I_STAGE, agent_slot]
    if stage == RING:
        for d in range(2):
            delta = 2 * d - 1
            if loses_exit(sf[base], si[base], diverge_theta, ring_radius, agent_slot, delta):
                mask[N_ACCEL * (delta + 1):N_ACCEL * (delta + 2)] = 0
    if own >= 0 and stage in (ENTRY_ARC, EXIT_ARC):
        for a in range(N_ACTIONS):
            if a % N_ACCEL > own % N_ACCEL:
                mask[a] = 0
    return order_candidates(mask, own, out)


@njit(cache=True)
def set_candidates(node: int, agent: int, slots: np.ndarray, base: int, ints: np.ndarray,
                   cand: np.ndarray, sf: np.ndarray, si: np.ndarray, default: np.ndarray,
                   diverge_theta: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray) -> None:
    """Candidate actions of planned agent ``agent`` for the children of ``node``.

    In the state of node ``base``; an agent given up on the path (``T_GIVEN_UP``) has one, its
    default action.
    """
    slot = slots[agent]
    if (ints[T_GIVEN_UP, node] >> agent) & 1:
        cand[node, 0] = reference_action(default[base, slot])
        ints[T_N_CAND, node] = 1
        return
    ints[T_N_CAND, node] = candidate_count(slot, base, sf, si, default, diverge_theta,
                                           ring_radius, kp, cand[node])


@njit(cache=True)
def init_root(ints: np.ndarray, floats: np.ndarray, cand: np.ndarray, sf: np.ndarray,
              si: np.ndarray, default: np.ndarray, refused: np.ndarray, counts: np.ndarray,
              seg: np.ndarray,
              merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
              drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
              kp: np.ndarray, levels: np.ndarray, slots: np.ndarray) -> None:
    """Make node 0 the root over the state already stored at ``sf[0]``, ``si[0]``."""
    ints[T_PARENT, 0] = -1
    ints[T_LEVEL, 0] = 0
    ints[T_ACTION, 0] = -1
    ints[T_BASE, 0] = 0
    ints[T_N_CHILDREN, 0] = 0
    ints[T_FLAGS, 0] = SAFE
    ints[T_GIVEN_UP, 0] = 0
    floats[:, 0] = 0.0
    state_rules(sf[0], si[0], seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                ring_radius, kp, levels, default[0], refused[0])
    set_candidates(0, 0, slots, 0, ints, cand, sf, si, default, diverge_theta, ring_radius, kp)
    counts[:] = 0
    counts[K_NODES] = 1


@njit(cache=True)
def step_value(f_before: np.ndarray, i_before: np.ndarray, fs: np.ndarray, ins: np.ndarray,
               t: float, seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
               conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
               ring_radius: np.ndarray, kp: np.ndarray, sp: np.ndarray, horizon: int,
               w: np.ndarray, v_des: float, slots: np.ndarray, wt: np.ndarray,
               vc: np.ndarray) -> tuple:
    """Assessment of the state after a step and the step's value to each planned agent.

    Returns:
        ``(values [A], pair_index, pair_values, vehicle_values)``: ``rollout.step_values``
        of the paper's components with the pair risks and C2B penalty of ``assess_kernel`` on
        ``fs``, ``ins`` (time ``t``), and that assessment's arrays.
    """
    idx, out, veh, _ = assess_kernel(fs, ins, t, seg, merge_theta, diverge_theta, conflicts,
                                     drivable, fillets, ring_radius, kp, sp, horizon)
    values = assessed_values(f_before, i_before, fs, ins, idx, out, veh, conflicts, kp, w, v_des,
                             slots, wt, vc)
    return values, idx, out, veh


@njit(cache=True)
def assessed_values(f_before: np.ndarray, i_before: np.ndarray, fs: np.ndarray,
                    ins: np.ndarray, idx: np.ndarray, out: np.ndarray, veh: np.ndarray,
                    conflicts: np.ndarray, kp: np.ndarray, w: np.ndarray, v_des: float,
                    slots: np.ndarray, wt: np.ndarray, vc: np.ndarray) -> np.ndarray:
    """``[A]`` values of a step (:func:`step_value`) from the assessment of its end state."""
    comps = components_kernel(f_before, i_before, fs, ins, idx[0], idx[1], out[ROW_Q], idx[2],
                              veh[1], w, v_des, kp[P_DT])
    return step_values(comps, i_before, fs, ins, slots, idx[0], idx[1], out[ROW_Q], idx[2],
                       wt, vc, conflicts, kp)


@njit(cache=True)
def agent_risk(slot: int, idx: np.ndarray, out: np.ndarray, veh: np.ndarray, sp: np.ndarray,
               status: int, forced_entry: bool) -> tuple[bool, float]:
    """(safe, risk score) of the CAV in ``slot`` after a step, from its assessment.

    Unsafe: a crash or leaving the road (score :data:`UNSAFE_RISK`), a pair over its
    threshold (score: the largest ``Q / Q_th`` of the agent's pairs), C2B at or under
    ``c2b_min`` (adds ``1 +`` the shortfall), or ``forced_entry``: the step took the CAV past
    a yield point whose gap was refused (adds 1). :func:`agent_verdict` of
    :func:`pair_ratio` and the CAV's ``d_c2b``.
    """
    return agent_verdict(pair_ratio(slot, idx, out), veh[0, slot], sp, status, forced_entry)


@njit(cache=True)
def assessed_risk(slot: int, fs: np.ndarray, ins: np.ndarray, t: float, seg: np.ndarray,
                  merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                  drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                  kp: np.ndarray, sp: np.ndarray, horizon: int,
                  forced_entry: bool) -> tuple[bool, float]:
    """:func:`agent_risk` of the CAV in ``slot`` in the state ``fs, ins`` at ``t`` [s].

    Assesses only that CAV's pairs and C2B distance (``assess_vehicle_kernel``): the same
    verdict as :func:`agent_risk` on the full assessment, for the callers that need one
    agent's (the fallback's :func:`held_risk`, the decoupled mode's arms, the shield).
    """
    idx, out, d_c2b = assess_vehicle_kernel(fs, ins, t, seg, merge_theta, diverge_theta,
                                            conflicts, drivable, fillets, ring_radius, kp, sp,
                                            horizon, slot)
    return agent_verdict(pair_ratio(slot, idx, out), d_c2b, sp, ins[I_STATUS, slot],
                         forced_entry)


@njit(cache=True)
def pair_ratio(slot: int, idx: np.ndarray, out: np.ndarray) -> float:
    """Largest ``Q / Q_th`` of the assessed pairs of the vehicle in ``slot`` (0 if none)."""
    ratio = 0.0
    for p in range(idx.shape[1]):
        if idx[0, p] == slot or idx[1, p] == slot:
            ratio = max(ratio, out[ROW_Q, p] / out[ROW_THRESHOLD, p])
    return ratio


@njit(cache=True)
def agent_verdict(ratio: float, d_c2b: float, sp: np.ndarray, status: int,
                  forced_entry: bool) -> tuple[bool, float]:
    """(safe, risk score) of a CAV from its :func:`pair_ratio` and C2B distance [m].

    ``status``: the CAV's status after the step; see :func:`agent_risk`.
    """
    if status in (COLLIDED, OFFROAD):
        return False, UNSAFE_RISK
    if status != ACTIVE:
        return True, 0.0
    safe = not forced_entry and ratio <= 1.0
    risk = max(1.0 if forced_entry else 0.0, ratio)
    if d_c2b <= sp[S_C2B_MIN]:
        safe = False
        risk += 1.0 + sp[S_C2B_MIN] - d_c2b
    return safe, risk


@njit(cache=True, inline="always")
def hard_step(forced_entry: bool, status: int) -> bool:
    """Whether a step crashed a CAV, took it off the road or broke the yield rule.

    ``status``: the CAV's status after the step; ``forced_entry``: the step broke the yield
    rule. Such steps are the ``HARD`` candidates of the fallbacks.
    """
    return forced_entry or status in (COLLIDED, OFFROAD)


@njit(cache=True)
def agent_parts(idx: np.ndarray, out: np.ndarray, veh: np.ndarray, slots: np.ndarray,
                parts: np.ndarray) -> None:
    """``parts [A, 2]``: each planned agent's :func:`pair_ratio` and ``d_c2b`` [m]."""
    for a in range(slots.shape[0]):
        parts[a, 0] = pair_ratio(slots[a], idx, out)
        parts[a, 1] = veh[0, slots[a]]


@njit(cache=True)
def expand(x: int, path_actions: np.ndarray, ints: np.ndarray, floats: np.ndarray,
           children: np.ndarray, cand: np.ndarray, reward: np.ndarray, value0: np.ndarray,
           parts: np.ndarray, sf: np.ndarray, si: np.ndarray, st: np.ndarray, default: np.ndarray,
           refused: np.ndarray, counts: np.ndarray, seg: np.ndarray,
           merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
           drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
           kp_nominal: np.ndarray, kp_rollout: np.ndarray, sp: np.ndarray, horizon: int,
           w: np.ndarray, levels: np.ndarray, slots: np.ndarray, wt: np.ndarray,
           cfg: np.ndarray, vc: np.ndarray, noise: np.ndarray, drivers: np.ndarray) -> int:
    """Expand the next candidate of node ``x``; return the child's id (module docstring).

    ``path_actions[:k]`` are the actions fixed for agents ``0 .. k-1`` in the node's step
    (``k`` the node's agent). The child is evaluated (its ``value0``) with a rollout only
    when it is safe. An agent no longer on the road at the node's state is not validated,
    nor one given up on the path (its child is ``FORCED``).

    A child whose action is its agent's default, below the first agent of a step, reaches
    the state of ``x`` itself (the same step from the same base with the same actions:
    ``x`` had that agent on its default already); it takes the state, step values and
    assessment parts of ``x`` instead of stepping and assessing again (bit for bit the same).
    """
    n_agents = slots.shape[0]
    lvl = ints[T_LEVEL, x]
    k = lvl % n_agents
    c = counts[K_NODES]
    counts[K_NODES] += 1
    counts[K_EXPANDED] += 1
    nc = ints[T_N_CHILDREN, x]
    action = cand[x, nc]
    children[x, nc] = c
    ints[T_N_CHILDREN, x] = nc + 1
    base = ints[T_BASE, x]
    ints[T_PARENT, c] = x
    ints[T_LEVEL, c] = lvl + 1
    ints[T_ACTION, c] = action
    ints[T_N_CHILDREN, c] = 0
    ints[T_N_CAND, c] = 0
    given_up = (ints[T_GIVEN_UP, x] >> k) & 1 == 1
    ints[T_GIVEN_UP, c] = ints[T_GIVEN_UP, x]
    floats[:, c] = 0.0

    f = sf[c]
    i = si[c]
    dt = kp_nominal[P_DT]
    t0 = st[base]
    slot = slots[k]
    shared = k > 0 and action == default[base, slot]
    if shared:
        f[:] = sf[x]
        i[:] = si[x]
        reward[c] = reward[x]
        parts[c] = parts[x]
    else:
        f[:] = sf[base]
        i[:] = si[base]
        nominal_step(f, i, t0, default[base], slots, step_actions(path_actions, k, action),
                     seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                     ring_radius, kp_nominal, levels)
        fpred, ipred = predict_kernel(f, i, t0 + dt, seg, merge_theta, diverge_theta,
                                      conflicts, drivable, fillets, ring_radius, kp_nominal,
                                      horizon)
    st[c] = t0 + dt
    judged = -1  # the slot whose pairs are assessed already, own_out and own_c2b theirs
    own_out = np.empty((N_PAIR_ROWS, 0))
    own_c2b = math.nan
    if si[base][I_STATUS, slot] == ACTIVE and not given_up:
        if not shared:  # the agent's own pairs first: most pruned children need no more
            idx, own_out, own_c2b = assess_vehicle_from_prediction(
                f, i, fpred, ipred, conflicts, drivable, fillets, sp, slot)
            judged = slot
            parts[c, k, 0] = pair_ratio(slot, idx, own_out)
            parts[c, k, 1] = own_c2b
        forced_entry = passes_refused_gap(refused[base, slot], f, i, seg, slot, -levels[0], dt)
        safe, risk = agent_verdict(parts[c, k, 0], parts[c, k, 1], sp, i[I_STATUS, slot],
                                   forced_entry)
        hard = hard_step(forced_entry, i[I_STATUS, slot])
    else:
        safe, risk, hard = True, 0.0, False
    flags = FORCED if given_up else SAFE if safe else 0
    if not shared:
        if safe:
            idx, out, veh, _ = assess_rest_from_prediction(f, i, fpred, ipred, conflicts,
                                                           drivable, fillets, sp, judged,
                                                           own_out, own_c2b)
            reward[c] = assessed_values(sf[base], si[base], f, i, idx, out, veh, conflicts,
                                        kp_nominal, w, cfg[C_V_DES], slots, wt, vc)
            agent_parts(idx, out, veh, slots, parts[c])
        else:
            flags |= UNVALUED
    value0[c] = reward[c]
    floats[T_RISK, c] = risk
    if hard:
        flags |= HARD
    closes_step = k == n_agents - 1
    if closes_step:
        ints[T_BASE, c] = c
        state_rules(f, i, seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                    ring_radius, kp_nominal, levels, default[c], refused[c])
        if not any_scored_active(i, wt):
            flags |= TERMINAL
    else:
        ints[T_BASE, c] = base
    ints[T_FLAGS, c] = flags
    if (flags & (SAFE | FORCED)) == 0:
        counts[K_UNSAFE] += 1
        return c
    grow(c, ints, cand, reward, value0, sf, si, st, default, seg, merge_theta, diverge_theta,
         conflicts, drivable, fillets, ring_radius, kp_nominal, kp_rollout, w, slots, wt, cfg,
         vc, noise, drivers)
    return c


@njit(cache=True)
def value_node(c: int, ints: np.ndarray, reward: np.ndarray, parts: np.ndarray,
               sf: np.ndarray, si: np.ndarray, st: np.ndarray, default: np.ndarray,
               seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
               conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
               ring_radius: np.ndarray, kp_nominal: np.ndarray, sp: np.ndarray, horizon: int,
               w: np.ndarray, levels: np.ndarray, slots: np.ndarray, wt: np.ndarray,
               cfg: np.ndarray, vc: np.ndarray) -> None:
    """Give an ``UNVALUED`` node (about to be forced) the step values and parts it lacks.

    The node's step is taken again from its base with the actions on its path (the stored
    state of a node that closes a step has had its rules applied since), then valued as
    :func:`expand` values a safe child: the same numbers it would have had.
    """
    if (ints[T_FLAGS, c] & UNVALUED) == 0:
        return
    n_agents = slots.shape[0]
    k = (ints[T_LEVEL, c] - 1) % n_agents
    base = ints[T_BASE, ints[T_PARENT, c]]
    actions = np.full(n_agents, -1, dtype=np.int64)
    node = c
    for a in range(k, -1, -1):
        actions[a] = ints[T_ACTION, node]
        node = ints[T_PARENT, node]
    f = sf[base].copy()
    i = si[base].copy()
    nominal_step(f, i, st[base], default[base], slots, actions, seg, merge_theta, diverge_theta,
                 conflicts, drivable, fillets, ring_radius, kp_nominal, levels)
    values, idx, out, veh = step_value(sf[base], si[base], f, i, st[c], seg, merge_theta,
                                       diverge_theta, conflicts, drivable, fillets, ring_radius,
                                       kp_nominal, sp, horizon, w, cfg[C_V_DES], slots, wt, vc)
    reward[c] = values
    agent_parts(idx, out, veh, slots, parts[c])
    ints[T_FLAGS, c] &= ~UNVALUED


@njit(cache=True)
def grow(c: int, ints: np.ndarray, cand: np.ndarray, reward: np.ndarray, value0: np.ndarray,
         sf: np.ndarray, si: np.ndarray, st: np.ndarray, default: np.ndarray, seg: np.ndarray,
         merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
         drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
         kp_nominal: np.ndarray, kp_rollout: np.ndarray, w: np.ndarray, slots: np.ndarray,
         wt: np.ndarray, cfg: np.ndarray, vc: np.ndarray, noise: np.ndarray,
         drivers: np.ndarray) -> None:
    """Make an admissible new node ``c`` searchable: its rollout value and its candidates."""
    evaluate(c, ints, reward, value0, sf, si, st, seg, merge_theta, diverge_theta, conflicts,
             drivable, fillets, ring_radius, kp_rollout, w, slots, wt, cfg, vc, noise,
             drivers)
    n_agents = slots.shape[0]
    if ints[T_LEVEL, c] < cfg[C_D_MAX] * n_agents and (ints[T_FLAGS, c] & TERMINAL) == 0:
        set_candidates(c, ints[T_LEVEL, c] % n_agents, slots, ints[T_BASE, c], ints, cand, sf,
                       si, default, diverge_theta, ring_radius, kp_nominal)


@njit(cache=True)
def evaluate(c: int, ints: np.ndarray, reward: np.ndarray, value0: np.ndarray, sf: np.ndarray,
             si: np.ndarray, st: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
             diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
             fillets: np.ndarray, ring_radius: np.ndarray, kp_rollout: np.ndarray,
             w: np.ndarray, slots: np.ndarray, wt: np.ndarray, cfg: np.ndarray,
             vc: np.ndarray, noise: np.ndarray, drivers: np.ndarray) -> None:
    """``value0[c]``: the node's step values plus the discounted rollout to ``d_max``."""
    value0[c] = reward[c]
    if (ints[T_FLAGS, c] & TERMINAL) == 0:
        steps_done = math.floor((st[c] - st[0]) / kp_rollout[P_DT] + 0.5)
        n_roll = int(cfg[C_D_MAX]) - steps_done
        if n_roll > 0:
            value0[c] += cfg[C_GAMMA] * rollout(sf[c], si[c], st[c], n_roll, noise, drivers,
                                                seg, merge_theta, diverge_theta, conflicts,
                                                drivable, fillets, ring_radius, kp_rollout, w,
                                                cfg[C_V_DES], wt, cfg[C_GAMMA], slots, vc,
                                                cfg[C_HORIZON_VALUE])
        elif cfg[C_HORIZON_VALUE] > 0.0:
            value0[c] += cfg[C_GAMMA] * horizon_value(sf[c], si[c], slots, w, cfg[C_V_DES],
                                                      cfg[C_GAMMA], cfg[C_HORIZON_VALUE])


@njit(cache=True)
def admissible(flags: int) -> bool:
    """Whether a node may be selected: safe, or its agent's forced least risky action."""
    return (flags & (SAFE | FORCED)) != 0


@njit(cache=True)
def best_child(x: int, ints: np.ndarray, floats: np.ndarray, children: np.ndarray,
               qbounds: np.ndarray, e_exp: float) -> int:
    """UCB1 choice among the admissible children of ``x`` (-1 if there is none)."""
    best = -1
    best_score = -math.inf
    n_parent = floats[T_VISITS, x]
    span = qbounds[1] - qbounds[0]
    log_n = math.log(max(n_parent, 1.0))
    for m in range(ints[T_N_CHILDREN, x]):
        c = children[x, m]
        if not admissible(ints[T_FLAGS, c]):
            continue
        n = floats[T_VISITS, c]
        if n == 0.0:
            return c
        q = floats[T_VALUE, c] / n
        q_norm = (q - qbounds[0]) / span if span > 0.0 else 0.5
        score = q_norm + e_exp * math.sqrt(log_n / n)
        if score > best_score:
            best_score = score
            best = c
    return best


@njit(cache=True)
def force_in_search(x: int, path: np.ndarray, ints: np.ndarray, floats: np.ndarray,
                    children: np.ndarray, cand: np.ndarray, reward: np.ndarray,
                    value0: np.ndarray, parts: np.ndarray, sf: np.ndarray, si: np.ndarray,
                    st: np.ndarray, default: np.ndarray, seg: np.ndarray,
                    merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                    drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                    kp_nominal: np.ndarray, kp_rollout: np.ndarray, sp: np.ndarray,
                    horizon: int, w: np.ndarray, levels: np.ndarray, slots: np.ndarray,
                    wt: np.ndarray, cfg: np.ndarray, vc: np.ndarray, noise: np.ndarray,
                    drivers: np.ndarray) -> int:
    """The agent of ``x`` has no safe action: force its least risky one; return that child.

    Every candidate of ``x`` is expanded and unsafe. The one-step risk ``T_RISK`` ranks them,
    the ``HARD`` ones last (:func:`soft_first`), with the tolerance towards the default
    action of :func:`least_risky` (the decision re-ranks the first look-ahead step's by
    :func:`held_risk`). The forced child is evaluated and searched on for the other agents;
    below it the agent is given up (``T_GIVEN_UP``: its default action, not validated
    again), and its own choice one look-ahead step earlier on ``path`` is flagged ``DOOMED``
    (it led here).
    """
    n_agents = slots.shape[0]
    lvl = ints[T_LEVEL, x]
    n = ints[T_N_CHILDREN, x]
    risks = np.empty(n)
    for m in range(n):
        risks[m] = floats[T_RISK, children[x, m]]
    c = children[x, least_risky(soft_first(risks, ints[T_FLAGS, children[x, :n]]))]
    value_node(c, ints, reward, parts, sf, si, st, default, seg, merge_theta, diverge_theta,
               conflicts, drivable, fillets, ring_radius, kp_nominal, sp, horizon, w, levels,
               slots, wt, cfg, vc)
    ints[T_FLAGS, c] |= FORCED
    ints[T_GIVEN_UP, c] |= 1 << (lvl % n_agents)
    if lvl >= n_agents:
        ints[T_FLAGS, path[lvl - n_agents + 1]] |= DOOMED
    grow(c, ints, cand, reward, value0, sf, si, st, default, seg, merge_theta, diverge_theta,
         conflicts, drivable, fillets, ring_radius, kp_nominal, kp_rollout, w, slots, wt, cfg,
         vc, noise, drivers)
    return c


@njit(cache=True)
def held_risk(base: int, k: int, action: int, path_actions: np.ndarray,
              sf: np.ndarray, si: np.ndarray, st: np.ndarray, default: np.ndarray,
              seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
              conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
              ring_radius: np.ndarray, kp_nominal: np.ndarray, sp: np.ndarray, horizon: int,
              levels: np.ndarray, slots: np.ndarray, d_max: int, hold: int,
              cutoff: float) -> float:
    """Risk of ``action`` for planned agent ``k`` over ``d_max`` steps (the fallback's score).

    From the state of node ``base``, ``d_max`` nominal steps (the fallback window,
    ``MctsConfig.fallback_steps``, the horizon by default) with this action held for the
    first ``hold`` of them (``MctsConfig.fallback_hold_steps``; ``>= d_max``: all) and the
    agent's default action after, the actions ``path_actions[:k]`` of the earlier agents
    held, and every other CAV on the default policy; the score is the mean over the steps
    of the agent's risk score
    (``agent_risk``), so a crash within the window (:data:`UNSAFE_RISK`) outweighs any risk
    short of it. Infinite as soon as the
    sum so far over ``d_max`` exceeds ``cutoff`` (the scores are >= 0, so the mean would
    too; ``inf``: never).
    """
    f = sf[base].copy()
    i = si[base].copy()
    n_v = f.shape[1]
    actions = step_actions(path_actions, k, action)
    defaults = np.empty(n_v, dtype=np.int64)
    refusals = np.empty(n_v, dtype=np.int64)
    t = st[base]
    dt = kp_nominal[P_DT]
    total = 0.0
    for m in range(d_max):
        if m == hold:
            actions[k] = -1
        state_rules(f, i, seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                    ring_radius, kp_nominal, levels, defaults, refusals)
        nominal_step(f, i, t, defaults, slots, actions, seg, merge_theta, diverge_theta,
                     conflicts, drivable, fillets, ring_radius, kp_nominal, levels)
        t += dt
        status = i[I_STATUS, slots[k]]
        forced_entry = commits_to_refused_gap(refusals[slots[k]], i, slots[k])
        if status != ACTIVE:
            total += agent_risk(slots[k], np.zeros((3, 0), dtype=np.int64), np.zeros((8, 0)),
                                np.zeros((2, n_v)), sp, status, False)[1] * (d_max - m)
            break
        total += assessed_risk(slots[k], f, i, t, seg, merge_theta, diverge_theta, conflicts,
                               drivable, fillets, ring_radius, kp_nominal, sp, horizon,
                               forced_entry)[1]
        if total / d_max > cutoff:
            return math.inf
    return total / d_max


@njit(cache=True)
def held_risks(base: int, k: int, actions: np.ndarray, hard: np.ndarray, hint: np.ndarray,
               path_actions: np.ndarray, sf: np.ndarray, si: np.ndarray, st: np.ndarray,
               default: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
               diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
               fillets: np.ndarray, ring_radius: np.ndarray, kp_nominal: np.ndarray,
               sp: np.ndarray, horizon: int, levels: np.ndarray, slots: np.ndarray,
               d_max: int, hold: int) -> np.ndarray:
    """``[n]`` :func:`held_risk` of ``actions`` ``[n]`` (prior order) as the fallback ranks them.

    ``d_max``, ``hold``: the window and the steps each action is held in it [steps].

    ``hard [n]``: which are ``HARD``; ``hint [n]``: a guess of the scores (the one-step
    risks), only the order of the work depends on it. What :func:`least_risky` of
    :func:`soft_first` of the full scores chooses, and its bound, at a fraction of the cost:
    the ``HARD`` candidates are infinite without a look-ahead when one is not (``soft_first``
    makes them so), and the others are scored in the order of ``hint``, each stopped,
    infinite, once it exceeds ``1 + FALLBACK_TOLERANCE`` times the least score so far (its
    score is then above ``least_risky``'s bound, which no candidate can raise, and it is not
    the least). The scores below that bound are the full ones.
    """
    n = actions.shape[0]
    any_soft = False
    for m in range(n):
        any_soft = any_soft or not hard[m]
    risks = np.full(n, math.inf)
    least = math.inf
    for m in np.argsort(hint, kind="mergesort"):
        if any_soft and hard[m]:
            continue
        risks[m] = held_risk(base, k, actions[m], path_actions, sf, si, st, default, seg,
                             merge_theta, diverge_theta, conflicts, drivable, fillets,
                             ring_radius, kp_nominal, sp, horizon, levels, slots, d_max,
                             hold, least * (1.0 + FALLBACK_TOLERANCE))
        least = min(least, risks[m])
    return risks


@njit(cache=True)
def force_least_risky(x: int, path_actions: np.ndarray, ints: np.ndarray, floats: np.ndarray,
                      children: np.ndarray, reward: np.ndarray, parts: np.ndarray,
                      sf: np.ndarray, si: np.ndarray, st: np.ndarray, default: np.ndarray,
                      seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
                      conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                      ring_radius: np.ndarray, kp_nominal: np.ndarray, sp: np.ndarray,
                      horizon: int, w: np.ndarray, levels: np.ndarray, slots: np.ndarray,
                      wt: np.ndarray, cfg: np.ndarray, vc: np.ndarray,
                      prefer_default: bool) -> int:
    """Flag the least risky child of ``x`` ``FORCED``; return it (every child is unsafe).

    Least risky by :func:`held_risk` over ``cfg[C_FALLBACK_STEPS]`` steps among the children
    that are not ``HARD`` (all of them if every one is, :func:`held_risks`), within a
    tolerance of ``FALLBACK_TOLERANCE`` times the least risk: among the children that close,
    the first in prior order (the default action first). Two stopped vehicles close to each
    other are each least at risk standing still, so a strict minimum would hold them there
    for ever; the default action resolves who goes first by the priority rules. A window
    longer than the horizon lets the one that goes first be seen clearing the other (a car
    starting from rest needs more than 1.6 s to leave a neighbour's zone).

    With ``prefer_default`` (the agent has stood without a safe action for
    ``MctsConfig.standoff_s``) the default action is flagged instead, unless it is ``HARD``
    (a predicted crash, leaving the road or passing a refused gap): a driver stopped in a
    standoff that the priority rules give it creeps through at last, as people do, where the
    least risky action would be to stand for ever.
    """
    n = ints[T_N_CHILDREN, x]
    kids = children[x, :n]
    k = ints[T_LEVEL, x] % slots.shape[0]
    best = -1
    if prefer_default:
        own = reference_action(default[ints[T_BASE, x], slots[k]])
        for c in kids:
            if ints[T_ACTION, c] == own and (ints[T_FLAGS, c] & HARD) == 0:
                best = c
                break
    if best < 0:
        risks = held_risks(ints[T_BASE, x], k, ints[T_ACTION, kids],
                           (ints[T_FLAGS, kids] & HARD) != 0, floats[T_RISK, kids],
                           path_actions, sf, si, st, default, seg, merge_theta, diverge_theta,
                           conflicts, drivable, fillets, ring_radius, kp_nominal, sp, horizon,
                           levels, slots, int(cfg[C_FALLBACK_STEPS]),
                           int(cfg[C_FALLBACK_HOLD]))
        best = children[x, least_risky(risks)]
    value_node(best, ints, reward, parts, sf, si, st, default, seg, merge_theta, diverge_theta,
               conflicts, drivable, fillets, ring_radius, kp_nominal, sp, horizon, w, levels,
               slots, wt, cfg, vc)
    ints[T_FLAGS, best] |= FORCED
    return best


@njit(cache=True)
def soft_first(risks: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """``risks`` with the ``HARD`` candidates' set to infinity, unless every one is ``HARD``.

    An agent with no safe action avoids a crash, leaving the road and passing a refused gap
    before it weighs the risks of the rest: held over the horizon, entering against a
    refused gap can score less than standing at the yield line in a passing car's zone,
    since the nominal drivers yield to a committed car and the world's may not in time.

    Args:
        risks: ``[n]`` risk scores of the candidates, in prior order.
        flags: ``[n]`` their tree flags.
    """
    soft = (flags & HARD) == 0
    if not soft.any():
        return risks
    return np.where(soft, risks, np.inf)


@njit(cache=True)
def least_risky(risks: np.ndarray) -> int:
    """Index of the first risk (in prior order) within ``FALLBACK_TOLERANCE`` of the least."""
    bound = risks.min() * (1.0 + FALLBACK_TOLERANCE)
    for m in range(risks.shape[0]):
        if risks[m] <= bound:
            return m
    return 0


@njit(cache=True)
def step_actions(path_actions: np.ndarray, k: int, action: int) -> np.ndarray:
    """``[A]`` actions of one look-ahead step, -1 (the default) for the later agents.

    ``path_actions[:k]`` for the agents already chosen, ``action`` for agent ``k``.
    """
    out = np.full(path_actions.shape[0], -1, dtype=np.int64)
    out[:k] = path_actions[:k]
    out[k] = action
    return out


@njit(cache=True)
def widening_limit(visits: float, c_pw: float, alpha_pw: float) -> int:
    """Children a node with ``visits`` visits may have (``c_pw <= 0``: no limit)."""
    if c_pw <= 0.0:
        return N_ACTIONS
    return math.ceil(c_pw * (visits + 1.0) ** alpha_pw)


@njit(cache=True)
def backup(path: np.ndarray, n_path: int, value: np.ndarray, ints: np.ndarray,
           floats: np.ndarray, reward: np.ndarray, counts: np.ndarray, qbounds: np.ndarray,
           n_agents: int, gamma: float) -> None:
    """Add the returns ``value [A]`` of the last path node along the path.

    Each node gets the return of its own agent; the root counts the visit only.
    """
    g = value.copy()
    for m in range(n_path - 1, -1, -1):
        node = path[m]
        floats[T_VISITS, node] += 1.0
        if node != 0:
            agent = (ints[T_LEVEL, node] - 1) % n_agents
            floats[T_VALUE, node] += g[agent]
            q = floats[T_VALUE, node] / floats[T_VISITS, node]
            qbounds[0] = min(qbounds[0], q)
            qbounds[1] = max(qbounds[1], q)
        if m > 0 and (ints[T_LEVEL, node] - 1) % n_agents == 0:
            g = reward[path[m - 1]] + gamma * g
    counts[K_ITERATIONS] += 1


@njit(cache=True)
def search_capacity(capacity: int, n_agents: int) -> int:
    """Nodes the iterations may use: the rest is kept for the decision walk (``15 A``)."""
    return capacity - N_ACTIONS * n_agents


@njit(cache=True)
def iterate(ints: np.ndarray, floats: np.ndarray, children: np.ndarray, cand: np.ndarray,
            reward: np.ndarray, value0: np.ndarray, parts: np.ndarray, sf: np.ndarray,
            si: np.ndarray, st: np.ndarray, default: np.ndarray, refused: np.ndarray,
            counts: np.ndarray, qbounds: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
            diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
            fillets: np.ndarray, ring_radius: np.ndarray, kp_nominal: np.ndarray,
            kp_rollout: np.ndarray, sp: np.ndarray, horizon: int, w: np.ndarray,
            levels: np.ndarray, slots: np.ndarray, wt: np.ndarray, cfg: np.ndarray,
            vc: np.ndarray, noise: np.ndarray, drivers: np.ndarray) -> None:
    """Run ``noise.shape[0]`` iterations of the search.

    Iteration ``it`` draws its HDV noise from ``noise[it]`` (``[d_max, 2, V]``) and the HDV
    drivers of its rollouts from ``drivers[it]`` (``[N_DRAWN, V]``, ``rollout.apply_draws``).

    An unsafe expansion does not end the iteration: the selection goes on at the same node
    (the next candidate, or an admissible child), and an agent all of whose candidates turn
    out unsafe is forced (:func:`force_in_search`). An iteration ends without a backup only
    when the tree is full.
    """
    n_agents = slots.shape[0]
    max_level = int(cfg[C_D_MAX]) * n_agents
    capacity = search_capacity(ints.shape[1], n_agents)
    path = np.empty(max_level + 1, dtype=np.int64)
    path_actions = np.empty(n_agents, dtype=np.int64)
    for it in range(noise.shape[0]):
        if counts[K_NODES] >= capacity:
            break
        x = 0
        path[0] = 0
        n_path = 1
        leaf = -1
        while True:
            lvl = ints[T_LEVEL, x]
            if (ints[T_FLAGS, x] & TERMINAL) != 0 or lvl >= max_level:
                leaf = x
                break
            nc = ints[T_N_CHILDREN, x]
            c = best_child(x, ints, floats, children, qbounds, cfg[C_E_EXP])
            can_expand = nc < ints[T_N_CAND, x] and counts[K_NODES] < capacity
            if can_expand and (c < 0 or nc < widening_limit(floats[T_VISITS, x], cfg[C_C_PW],
                                                             cfg[C_ALPHA_PW])):
                c = expand(x, path_actions, ints, floats, children, cand, reward, value0, parts,
                           sf, si, st, default, refused, counts, seg, merge_theta, diverge_theta,
                           conflicts, drivable, fillets, ring_radius, kp_nominal, kp_rollout,
                           sp, horizon, w, levels, slots, wt, cfg, vc, noise[it],
                           drivers[it])
                if not admissible(ints[T_FLAGS, c]):
                    if ints[T_N_CHILDREN, x] < ints[T_N_CAND, x] or \
                            best_child(x, ints, floats, children, qbounds, 0.0) >= 0:
                        continue
                    c = force_in_search(x, path, ints, floats, children, cand, reward, value0,
                                        parts, sf, si, st, default, seg, merge_theta,
                                        diverge_theta, conflicts, drivable, fillets,
                                        ring_radius, kp_nominal, kp_rollout, sp, horizon, w,
                                        levels, slots, wt, cfg, vc, noise[it], drivers[it])
                path[n_path] = c
                n_path += 1
                leaf = c
                break
            if c < 0:
                break  # the tree is full before this node's agent found an action
            path_actions[lvl % n_agents] = ints[T_ACTION, c]
            path[n_path] = c
            n_path += 1
            x = c
        if leaf >= 0:
            backup(path, n_path, value0[leaf], ints, floats, reward, counts, qbounds,
                   n_agents, cfg[C_GAMMA])


@njit(cache=True)
def decide(ints: np.ndarray, floats: np.ndarray, children: np.ndarray, cand: np.ndarray,
           reward: np.ndarray, value0: np.ndarray, parts: np.ndarray, sf: np.ndarray,
           si: np.ndarray, st: np.ndarray, default: np.ndarray, refused: np.ndarray,
           counts: np.ndarray, qbounds: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
           diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
           fillets: np.ndarray, ring_radius: np.ndarray, kp_nominal: np.ndarray,
           kp_rollout: np.ndarray, sp: np.ndarray, horizon: int, w: np.ndarray,
           levels: np.ndarray, slots: np.ndarray, wt: np.ndarray, cfg: np.ndarray,
           vc: np.ndarray, noise: np.ndarray, drivers: np.ndarray,
           standoff: np.ndarray) -> np.ndarray:
    """``[A]`` chosen actions and, row 1, whether each was safe (1) or forced (0).

    Agent by agent down the first look-ahead step: the most visited admissible child that
    is not ``DOOMED``, else the most visited admissible one; if that is not safe (the agent
    has no safe action), or the search did not reach the node, its remaining candidates are
    expanded in prior order until one is safe, else the least risky over the horizon
    (:func:`force_least_risky`; its default action if ``standoff [A]`` is set for it).
    """
    n_agents = slots.shape[0]
    out = np.zeros((2, n_agents), dtype=np.int64)
    path_actions = np.empty(n_agents, dtype=np.int64)
    x = 0
    for k in range(n_agents):
        if ints[T_N_CAND, x] == 0:
            set_candidates(x, k, slots, ints[T_BASE, x], ints, cand, sf, si, default,
                           diverge_theta, ring_radius, kp_nominal)
        best = _most_visited(x, ints, floats, children, True)
        if best < 0:
            best = _most_visited(x, ints, floats, children, False)
        if best >= 0 and (ints[T_FLAGS, best] & SAFE) == 0:
            best = -1  # no safe action: re-ranked over the horizon below
        if best < 0:
            while ints[T_N_CHILDREN, x] < ints[T_N_CAND, x] and counts[K_NODES] < ints.shape[1]:
                c = expand(x, path_actions, ints, floats, children, cand, reward, value0, parts,
                           sf, si, st, default, refused, counts, seg, merge_theta, diverge_theta,
                           conflicts, drivable, fillets, ring_radius, kp_nominal, kp_rollout,
                           sp, horizon, w, levels, slots, wt, cfg, vc, noise,
                           drivers)
                if (ints[T_FLAGS, c] & SAFE) != 0:
                    best = c
                    break
        if best < 0:
            best = force_least_risky(x, path_actions, ints, floats, children, reward, parts,
                                     sf, si, st, default, seg, merge_theta, diverge_theta,
                                     conflicts, drivable, fillets, ring_radius, kp_nominal, sp,
                                     horizon, w, levels, slots, wt, cfg, vc, standoff[k])
        out[0, k] = ints[T_ACTION, best]
        out[1, k] = 1 if (ints[T_FLAGS, best] & SAFE) != 0 else 0
        path_actions[k] = out[0, k]
        x = best
    return out


@njit(cache=True)
def _most_visited(x: int, ints: np.ndarray, floats: np.ndarray, children: np.ndarray,
                  skip_doomed: bool) -> int:
    """Most visited admissible child of ``x`` (not ``DOOMED`` if ``skip_doomed``); -1 if none.

    Ties go to the higher ``Q``, then to the earlier expanded.
    """
    best = -1
    for m in range(ints[T_N_CHILDREN, x]):
        c = children[x, m]
        flags = ints[T_FLAGS, c]
        if not admissible(flags) or (skip_doomed and (flags & DOOMED) != 0):
            continue
        if best < 0:
            best = c
            continue
        n_c, n_b = floats[T_VISITS, c], floats[T_VISITS, best]
        if n_c > n_b or (n_c == n_b and n_c > 0.0
                         and floats[T_VALUE, c] / n_c > floats[T_VALUE, best] / n_b):
            best = c
    return best
