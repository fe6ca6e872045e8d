"""Decoupled UCT (``MctsConfig.mode = "decoupled"``): one tree level per look-ahead step.

Every node is the world after a joint step. At a node, each planned agent keeps its own
statistics per action (``ArmStats``) and picks its action by UCB1 over them, independently
of the others; the joint action selects (or creates) the child. Compared with the agent by
agent expansion of ``planners.search`` the tree is ``A`` times shallower for the same
horizon, but an agent's statistics mix the outcomes of the others' exploration.

Safety: an agent's action at a node is validated lazily, the first time the agent considers
it: one nominal step with that action and every other CAV on its default action, then the
agent's verdict from its own pairs and C2B distance and the yield rule
(``search.assessed_risk``, the ``search.agent_risk`` of ``safety.assess_kernel``).
Unsafe actions are pruned for that agent at that node; when all of an agent's candidates are
unsafe, the least risky by ``search.held_risk`` (with the same tolerance towards the default
action, and the ``HARD`` ones only if all are: ``search.held_risks``) is ``FORCED``.
Rollouts, values (each agent's statistics hold the returns of its own credit), backup
discounting and the decision (most visited admissible action of each agent at the root)
follow ``planners.search``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from planners.rollout import any_scored_active, nominal_step, passes_refused_gap, state_rules
from planners.search import (
    C_ALPHA_PW,
    C_C_PW,
    C_D_MAX,
    C_E_EXP,
    C_FALLBACK_HOLD,
    C_FALLBACK_STEPS,
    C_GAMMA,
    C_V_DES,
    K_EXPANDED,
    K_ITERATIONS,
    K_NODES,
    K_UNSAFE,
    assessed_risk,
    candidate_count,
    evaluate,
    hard_step,
    held_risks,
    least_risky,
    step_value,
    widening_limit,
)
from planners.tree import (
    FORCED,
    HARD,
    N_ACTIONS,
    SAFE,
    T_BASE,
    T_FLAGS,
    T_LEVEL,
    T_N_CHILDREN,
    T_PARENT,
    T_RISK,
    T_VISITS,
    TERMINAL,
)
from roundabout_env.kernel_params import P_DT
from roundabout_env.state import I_STATUS

UNCHECKED = 0
"""Arm flag: not validated yet."""
UNSAFE = 8
"""Arm flag: validated and unsafe (pruned for this agent at this node)."""

A_VISITS, A_VALUE, A_RISK = range(3)


@dataclass
class ArmStats:
    """Per-agent action statistics of a decoupled tree of capacity ``M`` for ``A`` agents.

    Attributes:
        stats: ``[M, A, 15, 3]`` float64: visits, summed return and one-step risk score
            (kept for inspection) per action.
        flags: ``[M, A, 15]`` int64: :data:`UNCHECKED`, ``SAFE``, :data:`UNSAFE`, ``FORCED``,
            ``HARD`` bits, indexed by action.
        cand: ``[M, A, 15]`` int64 candidate actions in prior order.
        n_cand: ``[M, A]`` int64 candidate counts (-1: not computed yet).
        joint: ``[M, A]`` int64 joint action that leads to each node.
        links: ``[2, M]`` int64 first child and next sibling of each node (-1: none).
    """

    stats: np.ndarray
    flags: np.ndarray
    cand: np.ndarray
    n_cand: np.ndarray
    joint: np.ndarray
    links: np.ndarray

    @classmethod
    def allocate(cls, capacity: int, n_agents: int) -> ArmStats:
        """Empty statistics for ``capacity`` nodes and ``n_agents`` agents."""
        return cls(stats=np.zeros((capacity, n_agents, N_ACTIONS, 3)),
                   flags=np.zeros((capacity, n_agents, N_ACTIONS), dtype=np.int64),
                   cand=np.full((capacity, n_agents, N_ACTIONS), -1, dtype=np.int64),
                   n_cand=np.full((capacity, n_agents), -1, dtype=np.int64),
                   joint=np.full((capacity, n_agents), -1, dtype=np.int64),
                   links=np.full((2, capacity), -1, dtype=np.int64))


@njit(cache=True)
def _step(base: int, actions: np.ndarray, slots: np.ndarray, sf: np.ndarray, si: np.ndarray,
          st: np.ndarray, default: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
          diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
          fillets: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray, levels: np.ndarray,
          f: np.ndarray, i: np.ndarray) -> None:
    """One nominal step from node ``base``'s state with ``actions`` (-1: default) into f, i."""
    f[:] = sf[base]
    i[:] = si[base]
    nominal_step(f, i, st[base], default[base], slots, actions, seg, merge_theta,
                 diverge_theta, conflicts, drivable, fillets, ring_radius, kp, levels)


@njit(cache=True)
def _check_arm(x: int, k: int, a: int, flags: np.ndarray, stats: np.ndarray, sf: np.ndarray,
               si: np.ndarray, st: np.ndarray, default: np.ndarray, refused: np.ndarray,
               counts: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
               diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
               fillets: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray, sp: np.ndarray,
               horizon: int, levels: np.ndarray, slots: np.ndarray) -> None:
    """Validate action ``a`` of agent ``k`` at node ``x`` (the others on their defaults)."""
    actions = np.full(slots.shape[0], -1, dtype=np.int64)
    actions[k] = a
    f = np.empty_like(sf[x])
    i = np.empty_like(si[x])
    _step(x, actions, slots, sf, si, st, default, seg, merge_theta, diverge_theta, conflicts,
          drivable, fillets, ring_radius, kp, levels, f, i)
    slot = slots[k]
    forced_entry = passes_refused_gap(refused[x, slot], f, i, seg, slot, -levels[0], kp[P_DT])
    safe, risk = assessed_risk(slot, f, i, st[x] + kp[P_DT], seg, merge_theta, diverge_theta,
                               conflicts, drivable, fillets, ring_radius, kp, sp, horizon,
                               forced_entry)
    flags[x, k, a] = SAFE if safe else UNSAFE
    if hard_step(forced_entry, i[I_STATUS, slot]):
        flags[x, k, a] |= HARD
    stats[x, k, a, A_RISK] = risk
    counts[K_EXPANDED] += 1
    if not safe:
        counts[K_UNSAFE] += 1


@njit(cache=True)
def _candidates(x: int, k: int, arms_cand: np.ndarray, n_cand: np.ndarray, sf: np.ndarray,
                si: np.ndarray, default: np.ndarray, diverge_theta: np.ndarray,
                ring_radius: np.ndarray, kp: np.ndarray, slots: np.ndarray) -> int:
    """Candidate count of agent ``k`` at node ``x`` (computed on first use)."""
    if n_cand[x, k] < 0:
        n_cand[x, k] = candidate_count(slots[k], x, sf, si, default, diverge_theta,
                                       ring_radius, kp, arms_cand[x, k])
    return n_cand[x, k]


@njit(cache=True)
def _select_arm(x: int, k: int, e_exp: float, explore: bool, arms_stats: np.ndarray,
                arms_flags: np.ndarray, arms_cand: np.ndarray, n_cand: np.ndarray,
                floats: np.ndarray, qbounds: np.ndarray, sf: np.ndarray, si: np.ndarray,
                st: np.ndarray, default: np.ndarray, refused: np.ndarray, counts: np.ndarray,
                seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
                conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                ring_radius: np.ndarray, kp: np.ndarray, sp: np.ndarray, horizon: int,
                levels: np.ndarray, slots: np.ndarray, cfg: np.ndarray) -> int:
    """Action of agent ``k`` at node ``x``; forced (least risky) when none is safe.

    UCB1 (``explore``) or most visited, over the safe candidates within the widening limit
    (further ones when none of those is safe).
    """
    n = _candidates(x, k, arms_cand, n_cand, sf, si, default, diverge_theta, ring_radius, kp,
                    slots)
    limit = widening_limit(floats[T_VISITS, x], cfg[C_C_PW], cfg[C_ALPHA_PW]) if explore \
        else n
    span = qbounds[1] - qbounds[0]
    log_n = math.log(max(floats[T_VISITS, x], 1.0))
    best = -1
    best_score = -math.inf
    seen = 0
    for m in range(n):
        a = arms_cand[x, k, m]
        if arms_flags[x, k, a] == UNCHECKED:
            _check_arm(x, k, a, arms_flags, arms_stats, sf, si, st, default, refused, counts,
                       seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                       ring_radius, kp, sp, horizon, levels, slots)
        if (arms_flags[x, k, a] & (SAFE | FORCED)) == 0:
            continue
        seen += 1
        visits = arms_stats[x, k, a, A_VISITS]
        if visits == 0.0:
            score = math.inf if explore else 0.0
        elif explore:
            q = arms_stats[x, k, a, A_VALUE] / visits
            q_norm = (q - qbounds[0]) / span if span > 0.0 else 0.5
            score = q_norm + e_exp * math.sqrt(log_n / visits)
        else:
            score = visits
        if score > best_score:
            best_score = score
            best = a
        if seen >= limit:
            break
    if best >= 0:
        return best
    others = default[x][slots].copy()
    actions = arms_cand[x, k, :n]
    risks = held_risks(x, k, actions, (arms_flags[x, k, actions] & HARD) != 0,
                       arms_stats[x, k, actions, A_RISK], others, sf, si, st, default, seg,
                       merge_theta, diverge_theta, conflicts, drivable, fillets, ring_radius, kp,
                       sp, horizon, levels, slots, int(cfg[C_FALLBACK_STEPS]),
                       int(cfg[C_FALLBACK_HOLD]))
    best = actions[least_risky(risks)]
    arms_flags[x, k, best] |= FORCED
    return best


@njit(cache=True)
def _find_child(x: int, joint: np.ndarray, arms_joint: np.ndarray, links: np.ndarray) -> int:
    c = links[0, x]
    while c >= 0:
        if np.all(arms_joint[c] == joint):
            return c
        c = links[1, c]
    return -1


@njit(cache=True)
def _new_child(x: int, joint: np.ndarray, ints: np.ndarray, floats: np.ndarray,
               reward: np.ndarray, value0: np.ndarray, sf: np.ndarray, si: np.ndarray,
               st: np.ndarray, default: np.ndarray,
               refused: np.ndarray, counts: np.ndarray, arms_joint: np.ndarray,
               links: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
               diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
               fillets: np.ndarray, ring_radius: np.ndarray, kp_nominal: np.ndarray,
               kp_rollout: np.ndarray, sp: np.ndarray, horizon: int, w: np.ndarray,
               levels: np.ndarray, slots: np.ndarray, wt: np.ndarray, cfg: np.ndarray,
               vc: np.ndarray, noise: np.ndarray, drivers: np.ndarray) -> int:
    """Create the child of ``x`` reached by ``joint``: step, values, defaults, rollout."""
    c = counts[K_NODES]
    counts[K_NODES] += 1
    ints[T_PARENT, c] = x
    ints[T_LEVEL, c] = ints[T_LEVEL, x] + 1
    ints[T_BASE, c] = c
    ints[T_N_CHILDREN, c] = 0
    ints[T_N_CHILDREN, x] += 1
    floats[:, c] = 0.0
    arms_joint[c] = joint
    links[1, c] = links[0, x]
    links[0, x] = c
    _step(x, joint, slots, sf, si, st, default, seg, merge_theta, diverge_theta, conflicts,
          drivable, fillets, ring_radius, kp_nominal, levels, sf[c], si[c])
    dt = kp_nominal[P_DT]
    st[c] = st[x] + dt
    f, i = sf[c], si[c]
    reward[c] = step_value(sf[x], si[x], f, i, st[c], seg, merge_theta, diverge_theta,
                           conflicts, drivable, fillets, ring_radius, kp_nominal, sp, horizon,
                           w, cfg[C_V_DES], slots, wt, vc)[0]
    floats[T_RISK, c] = 0.0
    state_rules(f, i, seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                ring_radius, kp_nominal, levels, default[c], refused[c])
    ints[T_FLAGS, c] = SAFE if any_scored_active(i, wt) else SAFE | TERMINAL
    evaluate(c, ints, reward, value0, sf, si, st, seg, merge_theta, diverge_theta, conflicts,
             drivable, fillets, ring_radius, kp_rollout, w, slots, wt, cfg, vc, noise,
             drivers)
    return c


@njit(cache=True)
def iterate_decoupled(ints: np.ndarray, floats: np.ndarray, reward: np.ndarray,
                      value0: np.ndarray, sf: np.ndarray, si: np.ndarray, st: np.ndarray,
                      default: np.ndarray, refused: np.ndarray,
                      counts: np.ndarray, qbounds: np.ndarray, arms_stats: np.ndarray,
                      arms_flags: np.ndarray, arms_cand: np.ndarray, n_cand: np.ndarray,
                      arms_joint: np.ndarray, links: np.ndarray, seg: np.ndarray,
                      merge_theta: np.ndarray, diverge_theta: np.ndarray,
                      conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                      ring_radius: np.ndarray, kp_nominal: np.ndarray, kp_rollout: np.ndarray,
                      sp: np.ndarray, horizon: int, w: np.ndarray, levels: np.ndarray,
                      slots: np.ndarray, wt: np.ndarray, cfg: np.ndarray, vc: np.ndarray,
                      noise: np.ndarray, drivers: np.ndarray) -> None:
    """Run ``noise.shape[0]`` decoupled iterations (module docstring)."""
    n_agents = slots.shape[0]
    d_max = int(cfg[C_D_MAX])
    capacity = ints.shape[1]
    path = np.empty(d_max + 1, dtype=np.int64)
    joint = np.empty(n_agents, dtype=np.int64)
    for it in range(noise.shape[0]):
        if counts[K_NODES] >= capacity:
            break
        x = 0
        path[0] = 0
        n_path = 1
        while True:
            if (ints[T_FLAGS, x] & TERMINAL) != 0 or ints[T_LEVEL, x] >= d_max:
                leaf = x
                break
            for k in range(n_agents):
                joint[k] = _select_arm(x, k, cfg[C_E_EXP], True, arms_stats, arms_flags,
                                       arms_cand, n_cand, floats, qbounds, sf, si, st, default,
                                       refused, counts, seg, merge_theta, diverge_theta,
                                       conflicts, drivable, fillets, ring_radius, kp_nominal,
                                       sp, horizon, levels, slots, cfg)
            c = _find_child(x, joint, arms_joint, links)
            if c < 0:
                if counts[K_NODES] >= capacity:
                    leaf = x
                    break
                c = _new_child(x, joint, ints, floats, reward, value0, sf, si, st, default,
                               refused, counts, arms_joint, links, seg, merge_theta,
                               diverge_theta, conflicts, drivable, fillets, ring_radius,
                               kp_nominal, kp_rollout, sp, horizon, w, levels, slots, wt, cfg,
                               vc, noise[it], drivers[it])
                path[n_path] = c
                n_path += 1
                leaf = c
                break
            path[n_path] = c
            n_path += 1
            x = c
        g = value0[leaf].copy()
        for m in range(n_path - 1, 0, -1):
            node = path[m]
            parent = path[m - 1]
            floats[T_VISITS, node] += 1.0
            for k in range(n_agents):
                a = arms_joint[node, k]
                arms_stats[parent, k, a, A_VISITS] += 1.0
                arms_stats[parent, k, a, A_VALUE] += g[k]
                q = arms_stats[parent, k, a, A_VALUE] / arms_stats[parent, k, a, A_VISITS]
                qbounds[0] = min(qbounds[0], q)
                qbounds[1] = max(qbounds[1], q)
            g = reward[parent] + cfg[C_GAMMA] * g
        floats[T_VISITS, 0] += 1.0
        counts[K_ITERATIONS] += 1


@njit(cache=True)
def decide_decoupled(floats: np.ndarray, sf: np.ndarray, si: np.ndarray, st: np.ndarray,
                     default: np.ndarray, refused: np.ndarray, counts: np.ndarray,
                     qbounds: np.ndarray, arms_stats: np.ndarray, arms_flags: np.ndarray,
                     arms_cand: np.ndarray, n_cand: np.ndarray, seg: np.ndarray,
                     merge_theta: np.ndarray, diverge_theta: np.ndarray,
                     conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                     ring_radius: np.ndarray, kp_nominal: np.ndarray, sp: np.ndarray,
                     horizon: int, levels: np.ndarray, slots: np.ndarray,
                     cfg: np.ndarray) -> np.ndarray:
    """``[2, A]``: each agent's most visited admissible root action and whether it is safe."""
    n_agents = slots.shape[0]
    out = np.zeros((2, n_agents), dtype=np.int64)
    for k in range(n_agents):
        a = _select_arm(0, k, 0.0, False, arms_stats, arms_flags, arms_cand, n_cand, floats,
                        qbounds, sf, si, st, default, refused, counts, seg, merge_theta,
                        diverge_theta, conflicts, drivable, fillets, ring_radius, kp_nominal,
                        sp, horizon, levels, slots, cfg)
        out[0, k] = a
        out[1, k] = 1 if (arms_flags[0, k, a] & SAFE) != 0 else 0
    return out
