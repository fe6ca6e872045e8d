"""Look-ahead pieces of the MCTS, in numba: default actions, one tree step, rollouts.

Everything here calls the simulator's own kernels: ``dynamics.step_kernel`` for every step, the
noise-free HDV model as the CAVs' default action
(``planners.default_policy.idm_discrete_actions``) and rollout policy,
``safety.assessment.assess_kernel`` for the safety validation and the pair risks, and
``rewards.components_kernel`` for the paper's reward components. There is no second model.

Values: a step is worth ``[A]`` values, one per planned agent (:func:`step_values`, the
value configuration ``vc`` of :data:`V_METHOD` .. :data:`V_FLOOR`). With a credit method
(the joint and decoupled searches) each agent's value is its credit of the paper's reward
(``rewards.credits_kernel``: the cooperative rewards ``R_i`` of the planned agents active at
the step's start, the pairwise coalition game with the C2C risks, allocated by the Shapley
value, equal shares or distance-weighted shares, as ``PaperRewardConfig.credit_method``
names). With :data:`VALUE_TEAM` (a CAV planning alone) every entry is ``sum_v wt[v] *
(Q_safety + Q_eff + Q_comfort + Q_lane)[v]``, ``wt = (1, lambda_cav, ...)``. Tree steps use
the full components with the pair risks and C2B penalty of the assessment; rollout steps
(beyond the tree, CAVs on the default policy, HDV noise sampled) skip the assessment for
speed, so they score ``Q_eff``, ``Q_comfort``, ``Q_lane`` and the crash / off-road part of
``Q_safety`` (no pair risks, so no coalition terms).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from planners.default_policy import idm_discrete_actions
from roundabout_env.actions import N_ACCEL
from roundabout_env.borrow import borrow
from roundabout_env.dynamics import (
    route_paths,
    step_buffers,
    step_kernel,
    step_kernel_into,
    stopping_distance,
)
from roundabout_env.geometry import EXIT_ARC, RING
from roundabout_env.hdv import gap_accepted, yield_distance
from roundabout_env.kernel_params import P_DT, P_LEN, P_WID
from roundabout_env.rewards import W_V, components_kernel, credits_kernel
from roundabout_env.routes import ring_exit_arc_length
from roundabout_env.state import (
    ACTIVE,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_RING_EXIT_S,
    F_S,
    F_V,
    F_V0,
    I_ARM_OUT,
    I_COMMITTED,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
)

D_ARM_OUT, D_TYPE, D_TRAITS, D_V0, D_CRIT_GAP, D_HEADWAY, D_REACTION = range(7)
"""Rows of a driver draw ``[N_DRAWN, V]`` (:func:`apply_draws`): exit arm (``< 0``: keep the
state's), driver type and failure-mode bits, desired speed [m/s], critical gap [s], IDM time
headway [s], reaction time [s] (``NaN`` desired speed: keep the state's driver)."""
N_DRAWN = 7

V_METHOD, V_LAMBDA, V_W_COALITION, V_FLOOR = range(4)
"""Entries of the value configuration ``vc``: credit method code (or :data:`VALUE_TEAM`),
``lambda_cav``, ``w_coalition``, ``distance_floor`` [m]."""
N_VALUE_CFG = 4
VALUE_TEAM = -1.0
"""``vc[V_METHOD]`` of the weighted team reward (no credit allocation)."""


@njit(cache=True)
def yield_refusals(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
                   diverge_theta: np.ndarray, conflicts: np.ndarray, ring_radius: np.ndarray,
                   kp: np.ndarray, out: np.ndarray) -> None:
    """Which CAVs the gap-acceptance rule holds at their next yield point now.

    ``out[v] = 1`` for an active CAV not yet committed to its yield point (entry yield line,
    or inner-lane exit across the outer lane) whose gap the HDV model's gap acceptance
    (``hdv.gap_accepted``, with the CAV's own critical gap) refuses now; 0 elsewhere.

    Args:
        fs: ``[N_FLOAT, V]`` float state.
        ins: ``[N_INT, V]`` int state.
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        ring_radius: ring lane radii [m].
        kp: kernel parameters.
        out: ``[V]`` int64, written.
    """
    _, _, d_major, d_minor = route_paths(fs, ins, seg, merge_theta, diverge_theta, conflicts,
                                         ring_radius)
    for v in range(fs.shape[1]):
        out[v] = 0
        if ins[I_STATUS, v] == ACTIVE and ins[I_IS_CAV, v] == 1 and ins[I_COMMITTED, v] == 0 \
                and not gap_accepted(fs, ins, conflicts, kp, d_major, d_minor, v):
            out[v] = 1


@njit(cache=True, inline="always")
def commits_to_refused_gap(refused: int, ins: np.ndarray, slot: int) -> bool:
    """Whether a step committed the CAV in ``slot`` to a yield point whose gap was refused.

    ``refused``: 1 if the gap was refused at the step's start (:func:`yield_refusals`);
    ``ins``: the int state after the step.
    """
    return refused == 1 and ins[I_COMMITTED, slot] == 1


@njit(cache=True)
def passes_refused_gap(refused: int, fs: np.ndarray, ins: np.ndarray, seg: np.ndarray,
                       slot: int, brake: float, dt: float) -> bool:
    """Whether a step took the CAV in ``slot`` past a yield point whose gap was refused.

    The search's yield rule. ``refused`` is :func:`yield_refusals`'s entry of the CAV at the
    step's start (1: the gap at its next yield point was refused); ``fs``, ``ins`` are the
    state after the step. The rule is broken when the gap was refused and the CAV is now
    committed to that yield point (:func:`commits_to_refused_gap`), or can no longer stop
    short of it braking at ``brake`` (the action set's hardest braking [m/s^2]): past that
    point of no return it crosses the line a step or more later, against a gap it had been
    refused. The stopping distance is the world's (``dynamics.stopping_distance``: its step
    moves a car ``v dt`` at the speed it had at the step's start, then brakes it), about
    ``v^2 / (2 brake) + v dt / 2``; until 2026-12-24 it was the continuous ``v^2 / (2
    brake)``, short by ``v dt / 2`` (0.4 m at 4 m/s), so a CAV could pass the point of no
    return without the rule seeing it.

    Args:
        refused: 1 if the CAV's gap was refused at the step's start, else 0.
        fs: ``[N_FLOAT, V]`` float state after the step.
        ins: ``[N_INT, V]`` int state after the step.
        seg: segment table.
        slot: the CAV's vehicle slot.
        brake: hardest braking of the action set, positive [m/s^2].
        dt: the world's step [s].
    """
    if commits_to_refused_gap(refused, ins, slot):
        return True
    if refused != 1:
        return False
    d = yield_distance(fs, ins, seg, slot)
    return not math.isnan(d) and stopping_distance(fs[F_V, slot], brake, dt) >= d


@njit(cache=True)
def state_rules(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
                diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
                fillets: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray,
                levels: np.ndarray, defaults: np.ndarray, refusals: np.ndarray) -> None:
    """The default actions and the yield refusals of one state, into ``[V]`` rows.

    The default actions are the IDM reference's (``default_policy.idm_discrete_actions``),
    the refusals :func:`yield_refusals`.
    """
    idm_discrete_actions(fs, ins, seg, merge_theta, diverge_theta, conflicts, drivable,
                         fillets, ring_radius, kp, levels, defaults)
    yield_refusals(fs, ins, seg, merge_theta, diverge_theta, conflicts, ring_radius, kp,
                   refusals)


def no_draws(n: int, n_vehicles: int) -> np.ndarray:
    """``[n, N_DRAWN, V]`` driver draws that keep every vehicle as the state has it."""
    out = np.full((n, N_DRAWN, n_vehicles), np.nan)
    out[:, D_ARM_OUT] = -1.0
    return out


@njit(cache=True)
def apply_draws(f: np.ndarray, i: np.ndarray, drawn: np.ndarray, diverge_theta: np.ndarray,
                ring_radius: np.ndarray) -> None:
    """Give the active HDVs of ``(f, i)`` the drivers and exits of one draw, in place.

    A new exit is written to a vehicle before its exit arc only; on the ring its ring exit
    arc length follows (``routes.ring_exit_arc_length``), on an entry lane the kernel sets it
    at the merge.

    Args:
        f: ``[N_FLOAT, V]`` float state.
        i: ``[N_INT, V]`` int state.
        drawn: ``[N_DRAWN, V]`` one draw (rows ``D_*``).
        diverge_theta: diverge angles [rad].
        ring_radius: ring lane radii [m].
    """
    for v in range(f.shape[1]):
        if i[I_IS_CAV, v] == 1 or i[I_STATUS, v] != ACTIVE:
            continue
        if not math.isnan(drawn[D_V0, v]):
            f[F_V0, v] = drawn[D_V0, v]
            f[F_CRIT_GAP, v] = drawn[D_CRIT_GAP, v]
            f[F_HEADWAY, v] = drawn[D_HEADWAY, v]
            f[F_REACTION, v] = drawn[D_REACTION, v]
            i[I_DRIVER_TYPE, v] = int(drawn[D_TYPE, v])
            i[I_TRAITS, v] = int(drawn[D_TRAITS, v])
        arm = int(drawn[D_ARM_OUT, v])
        stage = i[I_STAGE, v]
        if arm < 0 or stage >= EXIT_ARC:
            continue
        i[I_ARM_OUT, v] = arm
        if stage == RING:
            lane = i[I_LANE, v]
            radius = ring_radius[lane]
            f[F_RING_EXIT_S, v] = ring_exit_arc_length(f[F_S, v] / radius, radius,
                                                       diverge_theta[arm, lane])


@njit(cache=True)
def set_action(accel: np.ndarray, lane_change: np.ndarray, v: int, action: int,
               levels: np.ndarray) -> None:
    """Write discrete ``action`` of slot ``v`` into the command arrays."""
    accel[v] = levels[action % N_ACCEL]
    lane_change[v] = action // N_ACCEL - 1


@njit(cache=True)
def nominal_step(fs: np.ndarray, ins: np.ndarray, t: float, defaults: np.ndarray,
                 slots: np.ndarray, actions: np.ndarray, seg: np.ndarray,
                 merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                 drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                 kp: np.ndarray, levels: np.ndarray) -> None:
    """One look-ahead step of ``step_kernel`` in place, HDV noise off, lane keeper steering.

    Every CAV slot takes its default action (``defaults [V]``, -1 where it has none), then
    each planned agent ``k`` (vehicle ``slots[k]``) takes ``actions[k]`` where that is >= 0.

    Args:
        fs: ``[N_FLOAT, V]`` float state at ``t``, advanced in place.
        ins: ``[N_INT, V]`` int state at ``t``, advanced in place.
        t: time [s].
        defaults: ``[V]`` default discrete action per slot.
        slots: ``[A]`` vehicle slots of the planned agents.
        actions: ``[A]`` discrete actions of the planned agents (-1: their default).
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: kernel parameters.
        levels: ``[5]`` acceleration levels [m/s^2].
    """
    n_v = fs.shape[1]
    accel = np.zeros(n_v)
    lane_change = np.zeros(n_v, dtype=np.int64)
    for v in range(n_v):
        if defaults[v] >= 0:
            set_action(accel, lane_change, v, defaults[v], levels)
    for k in range(slots.shape[0]):
        if actions[k] >= 0:
            set_action(accel, lane_change, slots[k], actions[k], levels)
    step_kernel(fs, ins, t, seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                ring_radius, kp, accel, np.zeros(n_v), lane_change, np.ones(n_v, dtype=np.bool_),
                np.zeros((2, n_v)))


@njit(cache=True)
def team_reward(comps: np.ndarray, wt: np.ndarray) -> float:
    """``sum_v wt[v] * sum_c comps[c, v]`` [-]."""
    total = 0.0
    for v in range(wt.shape[0]):
        if wt[v] != 0.0:
            for c in range(comps.shape[0]):
                total += wt[v] * comps[c, v]
    return total


@njit(cache=True)
def step_values(comps: np.ndarray, i_b: np.ndarray, f_a: np.ndarray, i_a: np.ndarray,
                slots: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray, pair_q: np.ndarray,
                pair_kind: np.ndarray, wt: np.ndarray, vc: np.ndarray, conflicts: np.ndarray,
                kp: np.ndarray) -> np.ndarray:
    """``[A]`` value of one step to each planned agent (module docstring).

    Args:
        comps: ``[N_COMPONENTS, V]`` reward components of the step.
        i_b: ``[N_INT, V]`` int state before the step.
        f_a: ``[N_FLOAT, V]`` float state after it.
        i_a: ``[N_INT, V]`` int state after it.
        slots: ``[A]`` vehicle slots of the planned agents.
        pair_i: ``[P]`` first slot of each assessed pair (empty in rollouts).
        pair_j: ``[P]`` second slot of each pair.
        pair_q: ``[P]`` risk of each pair.
        pair_kind: ``[P]`` pair kind (``rewards.PAIR_C2C`` / ``PAIR_C2H``).
        wt: ``[V]`` reward weight per slot (:data:`VALUE_TEAM` only).
        vc: ``[N_VALUE_CFG]`` value configuration.
        conflicts: conflict points.
        kp: kernel parameters (vehicle footprint).
    """
    if vc[V_METHOD] == VALUE_TEAM:
        return np.full(slots.shape[0], team_reward(comps, wt))
    return credits_kernel(comps, i_b, f_a, i_a, slots, pair_i, pair_j, pair_q, pair_kind,
                          vc[V_LAMBDA], vc[V_W_COALITION], int(vc[V_METHOD]), vc[V_FLOOR],
                          conflicts, kp[P_LEN], kp[P_WID])


@njit(cache=True)
def any_scored_active(ins: np.ndarray, wt: np.ndarray) -> bool:
    """Whether a slot with reward weight is still on the road."""
    for v in range(wt.shape[0]):  # noqa: SIM110 (numba compiles no generator in any())
        if wt[v] != 0.0 and ins[I_STATUS, v] == ACTIVE:
            return True
    return False


@njit(cache=True)
def rollout(fs: np.ndarray, ins: np.ndarray, t: float, n_steps: int, noise: np.ndarray,
            drivers: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
            diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
            fillets: np.ndarray,
            ring_radius: np.ndarray, kp: np.ndarray, w: np.ndarray, v_des: float,
            wt: np.ndarray, gamma: float, slots: np.ndarray, vc: np.ndarray,
            horizon_weight: float) -> np.ndarray:
    """Discounted ``[A]`` values of ``n_steps`` steps, every CAV on the default (IDM) policy.

    The CAVs of the rollout's copy of the world are flagged as HDVs with zero noise, so
    ``step_kernel`` drives them with its own noise-free driver model (the only differences
    from ``idm_discrete_actions``: the model's accelerations are not rounded to the five levels,
    and a CAV commits to a gap as a human driver does, within braking distance of the yield
    line, rather than when it crosses it).

    Args:
        fs: ``[N_FLOAT, V]`` float state at ``t`` (not modified).
        ins: ``[N_INT, V]`` int state at ``t`` (not modified).
        t: time [s].
        n_steps: steps to simulate.
        noise: ``[>= n_steps, 2, V]`` standard normal HDV noise draws (scaled by ``kp``'s
            noise model; zeros give the nominal prediction).
        drivers: ``[N_DRAWN, V]`` the HDV drivers and exits of this rollout
            (:func:`apply_draws`; :func:`no_draws` keeps the state's).
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: kernel parameters of the look-ahead world.
        w: paper reward weights (``PaperRewardConfig.vector``).
        v_des: desired speed [m/s].
        wt: ``[V]`` reward weight per slot.
        gamma: discount per step.
        slots: ``[A]`` vehicle slots of the planned agents.
        vc: ``[N_VALUE_CFG]`` value configuration (:func:`step_values`).
        horizon_weight: weight of :func:`horizon_value` after the last step (0: none).

    Returns:
        ``[A]``: ``sum_m gamma^m r_m`` of each agent over the simulated steps, plus
        ``gamma^n_steps`` times the horizon value when ``horizon_weight > 0`` [-].
    """
    f = fs.copy()
    i = ins.copy()
    apply_draws(f, i, drivers, diverge_theta, ring_radius)
    n_v = f.shape[1]
    draws = noise.copy()
    for v in range(n_v):  # the CAVs drive like noise-free HDVs: step_kernel's own model
        if i[I_IS_CAV, v] == 1:
            i[I_IS_CAV, v] = 0
            draws[:, :, v] = 0.0
    seg, merge_theta, diverge_theta, conflicts, drivable, fillets, ring_radius, kp, w, wt, \
        slots, vc = borrow((seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                            ring_radius, kp, w, wt, slots, vc))
    return _rollout_steps(f, i, t, n_steps, draws, seg, merge_theta, diverge_theta, conflicts,
                          drivable, fillets, ring_radius, kp, w, v_des, wt, gamma, slots, vc,
                          horizon_weight, np.zeros(n_v), np.zeros(n_v, dtype=np.int64),
                          np.ones(n_v, dtype=np.bool_), np.zeros(0, dtype=np.int64),
                          np.zeros(0), np.zeros(n_v), np.empty_like(f), np.empty_like(i),
                          step_buffers(n_v, conflicts.shape[0]))


@njit(cache=True)
def _rollout_steps(f: np.ndarray, i: np.ndarray, t: float, n_steps: int, draws: np.ndarray,
                   seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
                   conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                   ring_radius: np.ndarray, kp: np.ndarray, w: np.ndarray, v_des: float,
                   wt: np.ndarray, gamma: float, slots: np.ndarray, vc: np.ndarray,
                   horizon_weight: float, idle: np.ndarray, no_lc: np.ndarray, keep: np.ndarray,
                   no_pairs_i: np.ndarray, no_pairs_q: np.ndarray, no_c2b: np.ndarray,
                   f_b: np.ndarray, i_b: np.ndarray, buffers: tuple) -> np.ndarray:
    """The steps of :func:`rollout` on its copy ``(f, i)`` of the world and noise ``draws``.

    ``horizon_weight``: :func:`horizon_value`'s weight after the last step (0: none);
    ``idle``, ``no_lc``, ``keep``: zero commands; ``no_pairs_*``, ``no_c2b``: the empty
    assessment the rollout rewards are scored with; ``f_b, i_b``: the state before a step;
    ``buffers``: ``step_buffers``. Works on borrowed views of its arrays
    (:mod:`roundabout_env.borrow`).
    """
    f, i, draws, idle, no_lc, keep, no_pairs_i, no_pairs_q, no_c2b, f_b, i_b = borrow(
        (f, i, draws, idle, no_lc, keep, no_pairs_i, no_pairs_q, no_c2b, f_b, i_b))
    buffers = borrow(buffers)
    dt = kp[P_DT]
    total = np.zeros(slots.shape[0])
    disc = 1.0
    for m in range(n_steps):
        if not any_scored_active(i, wt):
            break
        f_b[:] = f
        i_b[:] = i
        step_kernel_into(f, i, t, seg, merge_theta, diverge_theta, conflicts, drivable,
                         fillets, ring_radius, kp, idle, idle, no_lc, keep, draws[m], buffers)
        comps = components_kernel(f_b, i_b, f, i, no_pairs_i, no_pairs_i, no_pairs_q,
                                  no_pairs_i, no_c2b, w, v_des, dt)
        total += disc * step_values(comps, i_b, f, i, slots, no_pairs_i, no_pairs_i,
                                    no_pairs_q, no_pairs_i, wt, vc, conflicts, kp)
        disc *= gamma
        t += dt
    if horizon_weight > 0.0:
        total += disc * horizon_value(f, i, slots, w, v_des, gamma, horizon_weight)
    return total


@njit(cache=True)
def horizon_value(fs: np.ndarray, ins: np.ndarray, slots: np.ndarray, w: np.ndarray,
                  v_des: float, gamma: float, weight: float) -> np.ndarray:
    """``[A]`` value of the steps after the look-ahead horizon, from the state at it.

    Each planned CAV still on the road is charged the speed term of the paper's ``Q_eff``,
    ``-w_v (v - v_des)^2``, for every later step, as if it kept the speed it has at the
    horizon: ``weight * -w_v (v - v_des)^2 / (1 - gamma)`` (the discounted sum from the step
    after the horizon on). A leaf value, not a printed term (``MctsConfig.horizon_value``).

    Args:
        fs: ``[N_FLOAT, V]`` float state at the horizon.
        ins: ``[N_INT, V]`` int state at the horizon.
        slots: ``[A]`` vehicle slots of the planned agents.
        w: paper reward weights (``PaperRewardConfig.vector``).
        v_des: desired speed [m/s].
        gamma: discount per step.
        weight: weight of the estimate [-].
    """
    out = np.zeros(slots.shape[0])
    for a in range(slots.shape[0]):
        v = slots[a]
        if ins[I_STATUS, v] == ACTIVE:
            dv = fs[F_V, v] - v_des
            out[a] = -weight * w[W_V] * dv * dv / (1.0 - gamma)
    return out
