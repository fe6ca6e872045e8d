"""Per-agent rewards: the interim default and the paper's reward (Sec. III-D).

Interim reward (the env's current default, :func:`interim_rewards`) per CAV and step:

``progress_weight * ds / (v_des dt) - speed_weight * ((v - v_des) / v_des)^2``
``- collision_penalty [on collision] - offroad_penalty [off road] + exit_bonus [on exit]``

where ``ds`` is the distance driven along the lanes in the step (the odometer).

Paper reward (:func:`paper_rewards`), per step from the states before and after it and the
pairwise risks of the safety assessment (``safety.assess`` on the state after the step):

1. Four components per vehicle slot (``[V]``, dimensionless; 0 for a slot that is not active
   at the start of the step): :func:`q_safety`, :func:`q_eff`, :func:`q_comfort`,
   :func:`q_lane`, each documenting its equation and the choices where the paper is
   underspecified. Weights are in :class:`PaperRewardConfig`.
2. The cooperative individual reward ``R_i = (Q_self + lambda_i Q_other) / (1 + lambda_i (N -
   1))`` over a group of ``N`` vehicles (:func:`cooperative_rewards`).
3. Credit over the CAVs by the Shapley value of a pairwise game whose interaction terms are
   the C2C risks (:func:`interaction_matrix`, :mod:`roundabout_env.credit`), or by the
   ``equal`` / ``distance_weighted`` alternatives.

Pair risks come in as plain arrays so this module does not depend on the safety module's
internals: ``pair_i [P]``, ``pair_j [P]`` (vehicle slots, each unordered pair listed once),
``pair_q [P]`` (``Q_cc`` or ``Q_ch`` of the pair, finite, ``>= 0``), ``pair_kind [P]``
(:data:`PAIR_C2C` or :data:`PAIR_C2H`) and ``phi_c2b [V]`` (eq. dc2b, ``<= 0``, ``-inf`` at or
under the C2B limit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from roundabout_env.config import PaperRewardConfig, Params
from roundabout_env.credit import CREDIT_DISTANCE, CREDIT_METHODS, allocate, credit_kernel
from roundabout_env.geometry import CF_X, CF_Y, RING
from roundabout_env.shapes import rect_distance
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
    WorldState,
)

PAIR_C2C = 0
"""``pair_kind`` of a CAV-CAV pair (risk ``Q_cc``, eq. qc2c)."""
PAIR_C2H = 1
"""``pair_kind`` of a CAV-HDV pair (risk ``Q_ch``, eq. qc2h)."""

# Rows of reward_components().
C_SAFETY = 0
C_EFF = 1
C_COMFORT = 2
C_LANE = 3
N_COMPONENTS = 4

def reward_weights(params: Params) -> np.ndarray:
    """The ``[6]`` float64 weights :func:`interim_rewards` reads.

    Progress weight, speed weight, collision penalty, off-road penalty, exit bonus and
    ``v_des * dt``.
    """
    rc = params.reward
    d = params.dynamics
    return np.array([rc.progress_weight, rc.speed_weight, rc.collision_penalty,
                     rc.offroad_penalty, rc.exit_bonus, d.v_des * d.dt])


@njit(cache=True)
def interim_rewards(f_before: np.ndarray, i_before: np.ndarray, f_after: np.ndarray,
                    i_after: np.ndarray, slots: np.ndarray, weights: np.ndarray,
                    v_des: float) -> np.ndarray:
    """Interim reward of each slot in ``slots`` for one step.

    Args:
        f_before: float state at the start of the step.
        i_before: int state at the start of the step.
        f_after: float state at its end.
        i_after: int state at its end.
        slots: ``[A]`` vehicle slots of the agents.
        weights: :func:`reward_weights`.
        v_des: desired speed [m/s].

    Returns:
        ``[A]`` float64 rewards.
    """
    out = np.empty(slots.shape[0])
    for a in range(slots.shape[0]):
        v = slots[a]
        ds = f_after[F_ODOMETER, v] - f_before[F_ODOMETER, v]
        err = (f_after[F_V, v] - v_des) / v_des
        r = weights[0] * ds / weights[5] - weights[1] * err * err
        status = i_after[I_STATUS, v]
        if status != i_before[I_STATUS, v]:
            if status == COLLIDED:
                r -= weights[2]
            elif status == OFFROAD:
                r -= weights[3]
            elif status == EXITED:
                r += weights[4]
        out[a] = r
    return out


# ----------------------------------------------------------------------------------------
# Paper reward (Sec. III-D)
# ----------------------------------------------------------------------------------------

_W_C2C, _W_C2H, _W_C2B, _W_C2B_CAP, W_TERMINAL, W_V, _W_P, _W_PROGRESS, _W_A, _W_PHI, \
    _W_JERK, _W_POSITION, _W_TRANS, _W_EXIT = range(14)
"""Indices of the paper reward's weight vector; ``W_TERMINAL`` (the crash / off-road penalty)
is public for the game planners' rollouts, ``W_V`` (``w_v``) for the MCTS's horizon value."""


_DEFAULT = PaperRewardConfig()


def _weights(params: Params, config: PaperRewardConfig | None) -> np.ndarray:
    """The weight vector of ``config``, or of ``params.paper_reward`` when ``None``."""
    return (params.paper_reward if config is None else config).vector


def _config(config: PaperRewardConfig | None) -> PaperRewardConfig:
    return _DEFAULT if config is None else config


@njit(cache=True)
def _pair_error(n_vehicles: int, pair_i: np.ndarray, pair_j: np.ndarray, pair_q: np.ndarray,
                pair_kind: np.ndarray) -> int:
    """0 when the pairs are valid, else the code of the first problem found."""
    for p in range(pair_q.shape[0]):
        a = pair_i[p]
        b = pair_j[p]
        if a < 0 or b < 0 or a >= n_vehicles or b >= n_vehicles or a == b:
            return 1
        if not (math.isfinite(pair_q[p]) and pair_q[p] >= 0.0):
            return 2
        if pair_kind[p] != PAIR_C2C and pair_kind[p] != PAIR_C2H:
            return 3
    return 0


@njit(cache=True)
def _phi_valid(phi_c2b: np.ndarray) -> bool:
    return bool(np.all(phi_c2b <= 0.0))  # nan fails the comparison


def _pairs_checked(n_vehicles: int, pair_i: np.ndarray, pair_j: np.ndarray,
                   pair_q: np.ndarray, pair_kind: np.ndarray) -> tuple[np.ndarray, ...]:
    """Checked contiguous copies of the pair arrays; ``ValueError`` naming the bad one."""
    pi = np.ascontiguousarray(pair_i, dtype=np.int64)
    pj = np.ascontiguousarray(pair_j, dtype=np.int64)
    q = np.ascontiguousarray(pair_q, dtype=np.float64)
    kind = np.ascontiguousarray(pair_kind, dtype=np.int64)
    n_pairs = q.shape[0] if q.ndim == 1 else -1
    for name, arr in (("pair_i", pi), ("pair_j", pj), ("pair_q", q), ("pair_kind", kind)):
        if arr.shape != (n_pairs,):
            raise ValueError(f"{name} must be 1-D [P] like pair_q, got shape {arr.shape}")
    error = _pair_error(n_vehicles, pi, pj, q, kind)
    if error == 1:
        raise ValueError(f"pair_i, pair_j must be distinct vehicle slots in [0, {n_vehicles})")
    if error == 2:
        raise ValueError("pair_q must be finite risks >= 0")
    if error == 3:
        raise ValueError(f"pair_kind must be PAIR_C2C ({PAIR_C2C}) or PAIR_C2H ({PAIR_C2H})")
    return pi, pj, q, kind


def _phi_checked(n_vehicles: int, phi_c2b: np.ndarray) -> np.ndarray:
    phi = np.ascontiguousarray(phi_c2b, dtype=np.float64)
    if phi.shape != (n_vehicles,):
        raise ValueError(f"phi_c2b must be [V] = [{n_vehicles}], got shape {phi.shape}")
    if not _phi_valid(phi):
        raise ValueError("phi_c2b must be penalties <= 0 (-inf allowed) as in eq. dc2b")
    return phi


def _worlds_checked(before: WorldState, after: WorldState) -> None:
    if before.n != after.n:
        raise ValueError(f"before and after must have the same slots, got {before.n} and "
                         f"{after.n}")


def _slots_checked(slots: np.ndarray, n_vehicles: int) -> np.ndarray:
    sl = np.ascontiguousarray(slots, dtype=np.int64)
    if sl.ndim != 1 or (sl.size and (sl.min() < 0 or sl.max() >= n_vehicles
                                     or np.unique(sl).size != sl.size)):
        raise ValueError(f"slots must be distinct vehicle slots in [0, {n_vehicles}), got {sl}")
    return sl


@njit(cache=True)
def _safety_kernel(i_b: np.ndarray, i_a: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray,
                   pair_q: np.ndarray, pair_kind: np.ndarray, phi_c2b: np.ndarray,
                   w: np.ndarray, out: np.ndarray) -> None:
    for v in range(out.shape[0]):
        out[v] = 0.0
        if i_b[I_STATUS, v] != ACTIVE:
            continue
        out[v] = w[_W_C2B] * max(phi_c2b[v], -w[_W_C2B_CAP])
        status = i_a[I_STATUS, v]
        if status in (COLLIDED, OFFROAD):
            out[v] -= w[W_TERMINAL]
    for p in range(pair_q.shape[0]):
        cost = (w[_W_C2C] if pair_kind[p] == PAIR_C2C else w[_W_C2H]) * pair_q[p]
        if i_b[I_STATUS, pair_i[p]] == ACTIVE:
            out[pair_i[p]] -= cost
        if i_b[I_STATUS, pair_j[p]] == ACTIVE:
            out[pair_j[p]] -= cost


@njit(cache=True)
def _eff_kernel(f_b: np.ndarray, i_b: np.ndarray, f_a: np.ndarray, w: np.ndarray,
                v_des: float, dt: float, out: np.ndarray) -> None:
    for v in range(out.shape[0]):
        out[v] = 0.0
        if i_b[I_STATUS, v] != ACTIVE:
            continue
        dv = f_a[F_V, v] - v_des
        e = f_a[F_E, v]
        ds = f_a[F_ODOMETER, v] - f_b[F_ODOMETER, v]
        out[v] = -w[W_V] * dv * dv - w[_W_P] * e * e + w[_W_PROGRESS] * ds / (v_des * dt)


@njit(cache=True)
def _comfort_kernel(f_b: np.ndarray, i_b: np.ndarray, f_a: np.ndarray, w: np.ndarray,
                    dt: float, out: np.ndarray) -> None:
    for v in range(out.shape[0]):
        out[v] = 0.0
        if i_b[I_STATUS, v] != ACTIVE:
            continue
        a = f_a[F_ACCEL, v]
        yaw = f_a[F_YAW_RATE, v]
        jerk = (a - f_b[F_ACCEL, v]) / dt
        out[v] = -w[_W_A] * a * a - w[_W_PHI] * yaw * yaw - w[_W_JERK] * jerk * jerk


@njit(cache=True)
def _lane_kernel(i_b: np.ndarray, i_a: np.ndarray, w: np.ndarray, out: np.ndarray) -> None:
    for v in range(out.shape[0]):
        out[v] = 0.0
        if i_b[I_STATUS, v] != ACTIVE:
            continue
        status = i_a[I_STATUS, v]
        if status == ACTIVE and i_a[I_STAGE, v] == RING and \
                i_a[I_LANE, v] != i_a[I_PLAN_LANE, v]:
            out[v] -= w[_W_POSITION]
        if i_a[I_LC_RESULT, v] == 1:
            out[v] -= w[_W_TRANS]
        if status == EXITED:
            out[v] += w[_W_EXIT]


@njit(cache=True)
def components_kernel(f_b: np.ndarray, i_b: np.ndarray, f_a: np.ndarray, i_a: np.ndarray,
                      pair_i: np.ndarray, pair_j: np.ndarray, pair_q: np.ndarray,
                      pair_kind: np.ndarray, phi_c2b: np.ndarray, w: np.ndarray,
                      v_des: float, dt: float) -> np.ndarray:
    """The paper reward's components of every slot for one step, on raw arrays.

    Args:
        f_b: ``[F, V]`` float world array before the step.
        i_b: ``[I, V]`` int world array before the step.
        f_a: ``[F, V]`` float world array after the step.
        i_a: ``[I, V]`` int world array after the step.
        pair_i: ``[P]`` first slot of each pair of the safety assessment after the step
            (:class:`~roundabout_env.safety.SafetyReport`).
        pair_j: ``[P]`` second slot of each pair.
        pair_q: ``[P]`` risk ``Q`` of each pair.
        pair_kind: ``[P]`` ``KIND_C2C`` or ``KIND_C2H``.
        phi_c2b: ``[V]`` C2B penalty of each slot after the step.
        w: reward weight vector (``W_*`` indices of this module).
        v_des: desired speed [m/s].
        dt: step length [s].

    Returns:
        ``[N_COMPONENTS, V]`` rows ``C_SAFETY, C_EFF, C_COMFORT, C_LANE``.
    """
    out = np.empty((N_COMPONENTS, f_b.shape[1]))
    _safety_kernel(i_b, i_a, pair_i, pair_j, pair_q, pair_kind, phi_c2b, w, out[C_SAFETY])
    _eff_kernel(f_b, i_b, f_a, w, v_des, dt, out[C_EFF])
    _comfort_kernel(f_b, i_b, f_a, w, dt, out[C_COMFORT])
    _lane_kernel(i_b, i_a, w, out[C_LANE])
    return out


def q_safety(before: WorldState, after: WorldState, pair_i: np.ndarray, pair_j: np.ndarray,
             pair_q: np.ndarray, pair_kind: np.ndarray, phi_c2b: np.ndarray,
             config: PaperRewardConfig | None = None) -> np.ndarray:
    """``Q_safety`` of every slot for one step (paper Sec. III-D, eqs. dc2b, qc2c, qc2h).

    ``Q_safety_i = -w_c2c sum_{p in C2C(i)} Q_p - w_c2h sum_{p in C2H(i)} Q_p
    + w_c2b max(phi_c2b_i, -c2b_violation_penalty) - terminal_penalty [crash or off road]``

    * Attribution: the printed ``Q_risk^cc(s_i)`` is read as the sum of the risks of every
      pair vehicle ``i`` is in; each pair's risk is charged in full to both of its vehicles
      (an HDV gets its C2H pairs, relevant when HDVs are in a reward group).
    * Sign: eq. dc2b makes ``phi_c2b <= 0``, so the printed ``- w_c2b phi_c2b`` would reward
      nearing the boundary; the penalty is added instead (``+ w_c2b phi_c2b <= 0``).
    * ``phi_c2b = -inf`` is capped at ``-c2b_violation_penalty``.
    * ``terminal_penalty`` applies in the step the slot's status turns collided or off-road.

    Args:
        before: world at the start of the step (who takes part: slots active then).
        after: world at its end (the state the risks were assessed on).
        pair_i: ``[P]`` int vehicle slot of each pair's first vehicle.
        pair_j: ``[P]`` int vehicle slot of its second vehicle.
        pair_q: ``[P]`` risk ``Q_cc`` or ``Q_ch`` of the pair [-].
        pair_kind: ``[P]`` :data:`PAIR_C2C` or :data:`PAIR_C2H`.
        phi_c2b: ``[V]`` C2B penalty of each slot, ``<= 0`` [-].
        config: weights (defaults when ``None``).

    Returns:
        ``[V]`` float64, 0 for slots not active at the start of the step.

    Raises:
        ValueError: malformed pair inputs (naming the argument), or ``before`` and ``after``
            with different slot counts (as for every reward function here).
    """
    w = _config(config).vector
    _worlds_checked(before, after)
    pi, pj, q, kind = _pairs_checked(before.n, pair_i, pair_j, pair_q, pair_kind)
    phi = _phi_checked(before.n, phi_c2b)
    out = np.empty(before.n)
    _safety_kernel(before.i, after.i, pi, pj, q, kind, phi, w, out)
    return out


def q_eff(before: WorldState, after: WorldState, params: Params,
          config: PaperRewardConfig | None = None) -> np.ndarray:
    """``Q_eff`` of every slot for one step: speed and path tracking, as printed.

    ``Q_eff_i = -w_v (v_i - v_des)^2 - w_p e_i^2 + w_progress ds_i / (v_des dt)``

    ``v`` and ``e`` are read after the step. ``p_ref`` is the centreline of the route's current
    lane (docs/design.md, "Departures from the printed paper: Rewards"), so ``|p - p_ref| = |e|``,
    the lateral offset (right after a granted lane change it is about one lane width and the lane
    keeper closes it). ``ds`` is the odometer increment; the progress term is not printed and off
    by default.

    Args:
        before: world at the start of the step.
        after: world at its end.
        params: world parameters (``v_des`` [m/s], ``dt`` [s]).
        config: weights (``params.paper_reward`` when ``None``).

    Returns:
        ``[V]`` float64, 0 for slots not active at the start of the step.
    """
    _worlds_checked(before, after)
    d = params.dynamics
    out = np.empty(before.n)
    _eff_kernel(before.f, before.i, after.f, _weights(params, config), d.v_des, d.dt, out)
    return out


def q_comfort(before: WorldState, after: WorldState, params: Params,
              config: PaperRewardConfig | None = None) -> np.ndarray:
    """``Q_comfort`` of every slot for one step, as printed plus an optional jerk term.

    ``Q_comfort_i = -w_a a_i^2 - w_phi phi_dot_i^2 - w_jerk ((a_i - a_i^prev) / dt)^2``

    ``a`` and ``phi_dot`` are the acceleration and relative heading rate applied during the
    step (``F_ACCEL``, ``F_YAW_RATE`` after it); ``a^prev`` is ``F_ACCEL`` before it (the
    previous step's, 0 before a vehicle's first step).

    Args:
        before: world at the start of the step.
        after: world at its end.
        params: world parameters (``dt`` [s]).
        config: weights (``params.paper_reward`` when ``None``).

    Returns:
        ``[V]`` float64, 0 for slots not active at the start of the step.
    """
    _worlds_checked(before, after)
    out = np.empty(before.n)
    _comfort_kernel(before.f, before.i, after.f, _weights(params, config), params.dynamics.dt,
                    out)
    return out


def q_lane(before: WorldState, after: WorldState,
           config: PaperRewardConfig | None = None) -> np.ndarray:
    """``Q_lane`` of every slot for one step.

    ``Q_lane_i = Q_position(l_i) - w_trans |delta_i|^2 + Q_exit(theta_i)`` with

    * ``Q_position = -w_position`` while the vehicle circulates (stage ring) in a lane other
      than the one its route leaves the ring from (``I_PLAN_LANE``), else 0. Only on the
      ring: that is where the lane is chosen (entry lanes feed their ring lane, and a
      vehicle leaves the ring from its current lane).
    * ``|delta_i|^2 = 1`` when a lane change was granted in the step (``I_LC_RESULT == 1``);
      a refused request changes nothing and costs nothing.
    * ``Q_exit = +w_exit`` in the step the vehicle leaves at the end of its route (status
      turns exited, so ``theta`` has reached its exit), else 0.

    Args:
        before: world at the start of the step.
        after: world at its end.
        config: weights (defaults when ``None``).

    Returns:
        ``[V]`` float64, 0 for slots not active at the start of the step.
    """
    _worlds_checked(before, after)
    out = np.empty(before.n)
    _lane_kernel(before.i, after.i, _config(config).vector, out)
    return out


def reward_components(before: WorldState, after: WorldState, params: Params,
                      pair_i: np.ndarray, pair_j: np.ndarray, pair_q: np.ndarray,
                      pair_kind: np.ndarray, phi_c2b: np.ndarray,
                      config: PaperRewardConfig | None = None) -> np.ndarray:
    """All four components of every slot in one kernel call.

    Args:
        before: world at the start of the step.
        after: world at its end.
        params: world parameters.
        pair_i: see :func:`q_safety`.
        pair_j: see :func:`q_safety`.
        pair_q: see :func:`q_safety`.
        pair_kind: see :func:`q_safety`.
        phi_c2b: see :func:`q_safety`.
        config: weights (``params.paper_reward`` when ``None``).

    Returns:
        ``[N_COMPONENTS, V]`` float64, rows :data:`C_SAFETY`, :data:`C_EFF`,
        :data:`C_COMFORT`, :data:`C_LANE`.
    """
    _worlds_checked(before, after)
    pi, pj, q, kind = _pairs_checked(before.n, pair_i, pair_j, pair_q, pair_kind)
    phi = _phi_checked(before.n, phi_c2b)
    d = params.dynamics
    return components_kernel(before.f, before.i, after.f, after.i, pi, pj, q, kind, phi,
                             _weights(params, config), d.v_des, d.dt)


def cooperation_coefficients(is_cav: np.ndarray,
                             config: PaperRewardConfig | None = None) -> np.ndarray:
    """``[G]`` ``lambda_i``: ``lambda_cav`` for CAVs, ``lambda_hdv`` (0.4) for HDVs."""
    cfg = _config(config)
    return np.where(np.asarray(is_cav) == 1, cfg.lambda_cav, cfg.lambda_hdv)


def cooperative_rewards(components: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Cooperative individual reward of each member of a group of ``N`` vehicles.

    ``R_i = (Q_self_i + lambda_i Q_other_i) / (1 + lambda_i (N - 1))`` with
    ``Q_self_i = Q_safety_i + Q_eff_i + Q_comfort_i + Q_lane_i`` and ``Q_other_i =
    sum_{j != i} (Q_safety_j + Q_eff_j + Q_lane_j)`` over the other group members (comfort is
    private, as printed). With equal ``lambda``, summed over the group every shared component
    has total weight 1 and comfort ``1 / (1 + lambda (N - 1))``: the mixing redistributes the
    group's outcome among its members rather than inflating it.

    Args:
        components: ``[N_COMPONENTS, N]`` components of the members (columns of
            :func:`reward_components`).
        lam: ``[N]`` cooperation coefficients in ``[0, 1]``.

    Returns:
        ``[N]`` float64 rewards; ``R_i = Q_self_i`` for ``N = 1`` or ``lambda_i = 0``.
    """
    c = np.ascontiguousarray(components, dtype=np.float64)
    lam = np.ascontiguousarray(lam, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != N_COMPONENTS or lam.shape != (c.shape[1],):
        raise ValueError(f"components must be [{N_COMPONENTS}, N] and lam [N], got "
                         f"{c.shape} and {lam.shape}")
    return _cooperative_kernel(c, lam)


@njit(cache=True)
def _cooperative_kernel(c: np.ndarray, lam: np.ndarray) -> np.ndarray:
    n = c.shape[1]
    shared = c[C_SAFETY] + c[C_EFF] + c[C_LANE]
    total = shared.sum()
    out = np.empty(n)
    for k in range(n):
        q_self = shared[k] + c[C_COMFORT, k]
        out[k] = (q_self + lam[k] * (total - shared[k])) / (1.0 + lam[k] * (n - 1))
    return out


@njit(cache=True)
def _interaction_kernel(slots: np.ndarray, n_vehicles: int, pair_i: np.ndarray,
                        pair_j: np.ndarray, pair_q: np.ndarray, pair_kind: np.ndarray,
                        weight: float) -> np.ndarray:
    index = np.full(n_vehicles, -1, dtype=np.int64)
    for a in range(slots.shape[0]):
        index[slots[a]] = a
    out = np.zeros((slots.shape[0], slots.shape[0]))
    for p in range(pair_q.shape[0]):
        if pair_kind[p] != PAIR_C2C:
            continue
        a = index[pair_i[p]]
        b = index[pair_j[p]]
        if a >= 0 and b >= 0:
            out[a, b] -= weight * pair_q[p]
            out[b, a] -= weight * pair_q[p]
    return out


def interaction_matrix(slots: np.ndarray, n_vehicles: int, pair_i: np.ndarray,
                       pair_j: np.ndarray, pair_q: np.ndarray, pair_kind: np.ndarray,
                       w_coalition: float) -> np.ndarray:
    """Pair terms of the coalition game: ``w_ab = -w_coalition * Q_cc(slot_a, slot_b)``.

    A C2C conflict between two CAVs of a coalition is a coordination failure of that
    coalition: it costs the coalition ``w_coalition Q_cc`` beyond its members' individual
    rewards, and the Shapley value charges half of it to each of the two CAVs. Only C2C
    pairs between two players count (HDVs are not players; their risks are in ``Q_safety``).
    The sign keeps the incentive right: a CAV's credit falls as its own C2C risks rise,
    whatever ``N`` and ``lambda``.

    Args:
        slots: ``[A]`` vehicle slots of the players (distinct).
        n_vehicles: number of vehicle slots ``V``.
        pair_i: see :func:`q_safety`.
        pair_j: see :func:`q_safety`.
        pair_q: see :func:`q_safety`.
        pair_kind: see :func:`q_safety`.
        w_coalition: weight of a pair's risk [-].

    Returns:
        ``[A, A]`` float64, symmetric, zero diagonal, ``<= 0``.

    Raises:
        ValueError: slots that are not distinct slots in ``[0, V)``, or malformed pairs.
    """
    sl = _slots_checked(slots, n_vehicles)
    pi, pj, q, kind = _pairs_checked(n_vehicles, pair_i, pair_j, pair_q, pair_kind)
    return _interaction_kernel(sl, n_vehicles, pi, pj, q, kind, float(w_coalition))


@njit(cache=True)
def _distance_kernel(fs: np.ndarray, ins: np.ndarray, slots: np.ndarray,
                     conflicts: np.ndarray, length: float, width: float) -> np.ndarray:
    out = np.empty(slots.shape[0])
    for a in range(slots.shape[0]):
        v = slots[a]
        best = math.inf
        for c in range(conflicts.shape[0]):
            best = min(best, math.hypot(fs[F_X, v] - conflicts[c, CF_X],
                                        fs[F_Y, v] - conflicts[c, CF_Y]))
        for j in range(fs.shape[1]):
            if j != v and ins[I_STATUS, j] == ACTIVE:
                best = min(best, rect_distance(fs[F_X, v], fs[F_Y, v], fs[F_PSI, v],
                                               fs[F_X, j], fs[F_Y, j], fs[F_PSI, j],
                                               length, width))
        out[a] = best
    return out


def conflict_distances(state: WorldState, slots: np.ndarray, params: Params) -> np.ndarray:
    """Distance of each slot to the interaction, for ``distance_weighted`` credit.

    ``d_i = min(distance from i's centre to the nearest conflict point (merge or crossing of
    the geometry), exact footprint distance to the nearest other active vehicle)``.

    Args:
        state: the world (the state after the step).
        slots: ``[A]`` vehicle slots.
        params: world parameters (geometry, footprint).

    Returns:
        ``[A]`` float64 distances [m].

    Raises:
        ValueError: slots that are not distinct slots in ``[0, V)``.
    """
    veh = params.vehicle
    return _distance_kernel(state.f, state.i, _slots_checked(slots, state.n),
                            params.geometry.conflicts, veh.length, veh.width)


@njit(cache=True)
def _slots_valid(slots: np.ndarray, i_b: np.ndarray) -> bool:
    n_v = i_b.shape[1]
    seen = np.zeros(n_v, dtype=np.bool_)
    for a in range(slots.shape[0]):
        v = slots[a]
        if v < 0 or v >= n_v or seen[v] or i_b[I_STATUS, v] != ACTIVE or i_b[I_IS_CAV, v] != 1:
            return False
        seen[v] = True
    return True


@njit(cache=True)
def credits_kernel(comps: np.ndarray, i_b: np.ndarray, f_a: np.ndarray, i_a: np.ndarray,
                   slots: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray,
                   pair_q: np.ndarray, pair_kind: np.ndarray, lambda_cav: float,
                   w_coalition: float, method: int, distance_floor: float,
                   conflicts: np.ndarray, length: float, width: float) -> np.ndarray:
    """Steps 2 and 3 of :func:`paper_rewards` in numba, for the planners' look-ahead.

    The players are the slots of ``slots`` active at the start of the step (the others get
    0); the method is a code of :data:`roundabout_env.credit.CREDIT_CODES`, Shapley in its
    closed form (:func:`roundabout_env.credit.credit_kernel`).

    Args:
        comps: ``[N_COMPONENTS, V]`` components of the step (:func:`components_kernel`).
        i_b: ``[I, V]`` int world array before the step.
        f_a: ``[F, V]`` float world array after the step (distances).
        i_a: ``[I, V]`` int world array after the step.
        slots: ``[A]`` vehicle slots of the planned CAVs.
        pair_i: see :func:`q_safety` (the assessment after the step).
        pair_j: see :func:`q_safety`.
        pair_q: see :func:`q_safety`.
        pair_kind: see :func:`q_safety`.
        lambda_cav: cooperation coefficient of the CAVs [-].
        w_coalition: weight of a C2C pair's risk in the coalition game [-].
        method: credit method code.
        distance_floor: ``distance_weighted``'s floor [m].
        conflicts: conflict points of the geometry.
        length: vehicle length [m].
        width: vehicle width [m].

    Returns:
        ``[A]`` float64 credits in the order of ``slots``.
    """
    n_a = slots.shape[0]
    out = np.zeros(n_a)
    players = np.empty(n_a, dtype=np.int64)
    index = np.empty(n_a, dtype=np.int64)
    n = 0
    for a in range(n_a):
        if i_b[I_STATUS, slots[a]] == ACTIVE:
            players[n] = slots[a]
            index[n] = a
            n += 1
    if n == 0:
        return out
    sl = players[:n]
    rewards = _cooperative_kernel(np.ascontiguousarray(comps[:, sl]), np.full(n, lambda_cav))
    interactions = _interaction_kernel(sl, i_b.shape[1], pair_i, pair_j, pair_q, pair_kind,
                                       w_coalition)
    distances = np.zeros(n)
    if method == CREDIT_DISTANCE:
        distances = _distance_kernel(f_a, i_a, sl, conflicts, length, width)
    shares = credit_kernel(rewards, interactions, method, distances, distance_floor)
    for m in range(n):
        out[index[m]] = shares[m]
    return out


def paper_rewards(before: WorldState, after: WorldState, slots: np.ndarray, params: Params,
                  pair_i: np.ndarray, pair_j: np.ndarray, pair_q: np.ndarray,
                  pair_kind: np.ndarray, phi_c2b: np.ndarray, method: str | None = None,
                  config: PaperRewardConfig | None = None) -> np.ndarray:
    """Each CAV agent's credit for one step: the paper's reward with Shapley allocation.

    1. :func:`reward_components` of every slot.
    2. :func:`cooperative_rewards` ``R_a`` over the group of the agents in ``slots`` (``N =
       A``; ``Q_other`` sums over the other agents), all CAVs, so ``lambda = lambda_cav``.
    3. The game ``v(c) = sum_{a in c} R_a + sum_{a < b in c} w_ab`` with the C2C terms of
       :func:`interaction_matrix`, allocated as :func:`roundabout_env.credit.credit` does
       (``shapley``: ``phi_a = R_a + 1/2 sum_b w_ab``, exact by enumeration).

    Args:
        before: world at the start of the step.
        after: world at its end; the pair risks are those of ``after``.
        slots: ``[A]`` vehicle slots of the CAV agents live at the start of the step.
        params: world parameters.
        pair_i: see :func:`q_safety`.
        pair_j: see :func:`q_safety`.
        pair_q: see :func:`q_safety`.
        pair_kind: see :func:`q_safety`.
        phi_c2b: see :func:`q_safety`.
        method: ``"shapley"``, ``"equal"`` or ``"distance_weighted"``; ``None`` takes
            ``config.credit_method``.
        config: weights (``params.paper_reward`` when ``None``).

    Returns:
        ``[A]`` float64 credits, in the order of ``slots``.

    Raises:
        ValueError: an unknown method, slots that are not distinct CAVs active at the start
            of the step, malformed pair inputs, or worlds with different slot counts.
    """
    cfg = params.paper_reward if config is None else config
    method = cfg.credit_method if method is None else method
    if method not in CREDIT_METHODS:
        raise ValueError(f"unknown credit method {method!r}; expected one of {CREDIT_METHODS}")
    sl = np.ascontiguousarray(slots, dtype=np.int64)
    if sl.ndim != 1 or not _slots_valid(sl, before.i):
        raise ValueError(f"slots must be distinct vehicle slots of CAVs active at the start "
                         f"of the step, got {sl}")
    _worlds_checked(before, after)
    pi, pj, q, kind = _pairs_checked(before.n, pair_i, pair_j, pair_q, pair_kind)
    phi = _phi_checked(before.n, phi_c2b)
    d = params.dynamics
    comps = components_kernel(before.f, before.i, after.f, after.i, pi, pj, q, kind, phi,
                              cfg.vector, d.v_des, d.dt)
    rewards = _cooperative_kernel(comps[:, sl], np.full(sl.shape[0], cfg.lambda_cav))
    interactions = _interaction_kernel(sl, before.n, pi, pj, q, kind, cfg.w_coalition)
    distances = conflict_distances(after, sl, params) if method == "distance_weighted" else None
    return allocate(rewards, interactions, method, distances, cfg.distance_floor)
