"""Hierarchical safety assessment (paper Sec. III-B): one call, every pair, one verdict.

:func:`assess` evaluates a world state the way the safety-pruned MCTS validates a node:

* pairs: every pair with at least one active CAV, C2C pairs once (``i < j``) and C2H pairs
  with the CAV first; HDV-HDV pairs are not assessed;
* ``d`` (eq. eq5_roundabout, exact rectangle distance), ``d_safe`` (eq. eq:dsafe),
  ``r_inst`` (eq. eq:risk_inst) now; ``R_T`` (eq. eq:risk_temp) over the nominal prediction
  of steps ``1 .. T`` (``T = SafetyConfig.horizon``) with the pair's current ``d_safe``;
  ``C_ih`` (eq. colli_prob_roundabout) as the largest one-step collision probability over
  the horizon, for C2H pairs; with ``SafetyConfig.parallel_lane_d_safe`` or
  ``opposite_lane_d_safe > 0`` a pair side by side
  (:func:`~roundabout_env.safety.risk.side_by_side`) gets the side-gap ``d_safe`` instead,
  now and at each predicted step at which the prediction has it side by side (the Table II
  one of its current values at the others);
  ``Q`` (eqs. qc2c, qc2h); a pair is violated when ``Q > Q_th`` (``q_th_cc`` or
  ``q_th_ch``);
* per vehicle, the C2B distance ``d_c2b`` and penalty ``phi_c2b`` (eq. dc2b);
* per CAV: safe unless one of its pairs is violated (``"cc"``, ``"ch"``) or ``d_c2b <=
  c2b_min`` (``"c2b"``, where ``phi_c2b = -inf``).

The prediction (:mod:`roundabout_env.safety.prediction`) rolls the whole world with the
simulator's ``step_kernel`` and the HDV noise off; CAVs keep their speed and lane. In the
prediction, a vehicle that leaves the map stops counting (its pairs add nothing from then
on); one the nominal prediction crashes or drives off the road stays where it stopped.

Shortcuts that leave the results unchanged (to ``3e-15`` for ``C_ih``): a predicted pair
whose centres are farther apart than twice the footprint half-diagonal plus ``d_safe`` (plus
``CUT_SIGMAS`` times a bound on the HDV position standard deviation, for C2H pairs) has
``rho = 0`` and ``C_ih = 0`` without computing its distance; see also
:func:`~roundabout_env.safety.collision.collision_probability_one`.

The functions of the single quantities live in :mod:`roundabout_env.safety.risk`,
:mod:`roundabout_env.safety.prediction` and :mod:`roundabout_env.safety.collision`, the
result type in :mod:`roundabout_env.safety.report`; :mod:`roundabout_env.safety` re-exports
the public ones.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from roundabout_env.borrow import borrow
from roundabout_env.geometry import boundary_edges, footprint_boundary_distance_to, wrap_pi
from roundabout_env.safety.collision import (
    CUT_SIGMAS,
    collision_probability_one,
)
from roundabout_env.safety.params import (
    S_C2B_MIN,
    S_DT,
    S_LEN,
    S_OPP_D_SAFE,
    S_PAR_D_SAFE,
    S_QTH_CC,
    S_QTH_CH,
    S_V_MAX,
    S_W1_CC,
    S_W1_CH,
    S_W2_CC,
    S_W2_CH,
    S_W3_CH,
    S_WID,
    nominal_kernel,
    safety_vector,
)
from roundabout_env.safety.prediction import (
    covariance_one,
    lane_radius,
    position_std_bound,
    predict_kernel,
)
from roundabout_env.safety.report import (
    FAIL_C2B,
    FAIL_CC,
    FAIL_CH,
    KIND_C2C,
    KIND_C2H,
    N_PAIR_ROWS,
    ROW_C_IH,
    ROW_D,
    ROW_D_SAFE,
    ROW_Q,
    ROW_R_INST,
    ROW_R_TEMP,
    ROW_THRESHOLD,
    ROW_VIOLATED,
    SafetyReport,
)
from roundabout_env.safety.risk import (
    SIDE_NONE,
    c2b_penalty_one,
    instantaneous_risk_one,
    rho_one,
    safe_distance_one,
    shared_zones_one,
    side_by_side,
    side_gap_d_safe,
    zone_mask_one,
)
from roundabout_env.shapes import corners_distance, rect_corners
from roundabout_env.state import (
    ACTIVE,
    EXITED,
    F_PHI,
    F_PSI,
    F_V,
    F_X,
    F_Y,
    I_AGENT,
    I_IS_CAV,
    I_LANE,
    I_STATUS,
)

if TYPE_CHECKING:
    from roundabout_env.config import Params
    from roundabout_env.state import WorldState

@njit(cache=True, inline="always")
def _corners(corners: np.ndarray, have: np.ndarray, fpred: np.ndarray, k: int, v: int,
             sp: np.ndarray) -> np.ndarray:
    """Footprint corners of vehicle ``v`` at step ``k``, computed once."""
    if not have[k, v]:
        rect_corners(fpred[k, F_X, v], fpred[k, F_Y, v], fpred[k, F_PSI, v], sp[S_LEN],
                     sp[S_WID], corners[k, v])
        have[k, v] = True
    return corners[k, v]


@njit(cache=True, inline="always")
def _position_variances(var: np.ndarray, have: np.ndarray, fpred: np.ndarray,
                        ipred: np.ndarray, k: int, h: int, sp: np.ndarray,
                        cov: np.ndarray) -> np.ndarray:
    """``(across-lane [m^2], along-lane [m^2], speed [m^2/s^2])`` variances of HDV ``h``."""
    if not have[k, h]:
        lane = ipred[k, I_LANE, h]
        covariance_one(k * sp[S_DT], lane, math.atan2(fpred[k, F_Y, h], fpred[k, F_X, h]),
                       sp, cov)
        rl = lane_radius(lane, sp)
        var[k, h, 0] = cov[0, 0]
        var[k, h, 1] = rl * rl * cov[1, 1]
        var[k, h, 2] = cov[2, 2]
        have[k, h] = True
    return var[k, h]


@njit(cache=True)
def _is_pair(ins: np.ndarray, i: int, j: int) -> bool:
    """Whether ``(i, j)`` is assessed: ``i`` an active CAV, ``j`` another active vehicle.

    C2C pairs are listed once (``i < j``).
    """
    if i == j or ins[I_STATUS, i] != ACTIVE or ins[I_IS_CAV, i] != 1 or \
            ins[I_STATUS, j] != ACTIVE:
        return False
    return ins[I_IS_CAV, j] != 1 or j > i


@njit(cache=True)
def _pairs(ins: np.ndarray, slot: int, own: bool) -> np.ndarray:
    """``[3, P]`` int64 rows ``i``, ``j``, kind of the assessed pairs, in assessment order.

    Every assessed pair when ``slot < 0``; else those of the vehicle in ``slot`` (``own``)
    or all the others (not ``own``).
    """
    n_v = ins.shape[1]
    n_p = 0
    for i in range(n_v):
        for j in range(n_v):
            if _is_pair(ins, i, j) and (slot < 0 or (i == slot or j == slot) == own):
                n_p += 1
    idx = np.empty((3, n_p), dtype=np.int64)
    n_p = 0
    for i in range(n_v):
        for j in range(n_v):
            if _is_pair(ins, i, j) and (slot < 0 or (i == slot or j == slot) == own):
                idx[0, n_p] = i
                idx[1, n_p] = j
                idx[2, n_p] = KIND_C2H if ins[I_IS_CAV, j] == 0 else KIND_C2C
                n_p += 1
    return idx


@njit(cache=True)
def _pair_rows(fs: np.ndarray, ins: np.ndarray, fpred: np.ndarray, ipred: np.ndarray,
               idx: np.ndarray, conflicts: np.ndarray, sp: np.ndarray, corners: np.ndarray,
               have_c: np.ndarray, var: np.ndarray, have_v: np.ndarray, cov: np.ndarray,
               scratch: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out [N_PAIR_ROWS, P]`` for the pairs ``idx`` (module docstring).

    ``fpred, ipred``: the nominal prediction ``[T + 1, ., V]``; ``corners [T + 1, V, 4, 2]``,
    ``var [T + 1, V, 3]`` with their ``have_*`` flags (all false), ``cov [5, 5]`` and
    ``scratch [20, 2]``: work arrays. Works on borrowed views of its arrays
    (:mod:`roundabout_env.borrow`).
    """
    fpred, ipred, corners, have_c, var, have_v, cov, scratch, out = borrow(
        (fpred, ipred, corners, have_c, var, have_v, cov, scratch, out))
    n_v = fs.shape[1]
    horizon = fpred.shape[0] - 1
    reach = 2.0 * 0.5 * math.sqrt(sp[S_LEN] ** 2 + sp[S_WID] ** 2)
    s_bound = np.empty(horizon + 1)
    for k in range(horizon + 1):
        s_bound[k] = position_std_bound(k * sp[S_DT], sp)
    masks = np.zeros(n_v, dtype=np.int64)
    for v in range(n_v):
        if ins[I_STATUS, v] == ACTIVE:
            masks[v] = zone_mask_one(fs[F_X, v], fs[F_Y, v], conflicts, sp)
    side_on = sp[S_PAR_D_SAFE] > 0.0 or sp[S_OPP_D_SAFE] > 0.0

    for p in range(idx.shape[1]):
        i = idx[0, p]
        j = idx[1, p]
        ch = idx[2, p] == KIND_C2H
        dv = fs[F_V, i] - fs[F_V, j]
        d0 = corners_distance(_corners(corners, have_c, fpred, 0, i, sp),
                              _corners(corners, have_c, fpred, 0, j, sp))
        ds_table = safe_distance_one(dv, wrap_pi(fs[F_PSI, i] - fs[F_PSI, j]),
                                     ins[I_LANE, i] - ins[I_LANE, j],
                                     shared_zones_one(masks[i], masks[j]), sp)
        side = side_by_side(ins, i, j, sp)
        ds = side_gap_d_safe(side, fs[F_PHI, i], fs[F_PHI, j], sp) if side != SIDE_NONE \
            else ds_table
        r_inst = instantaneous_risk_one(d0, ds, dv, sp[S_V_MAX])
        acc = 0.0
        c_max = 0.0
        for k in range(1, horizon + 1):
            if ipred[k, I_STATUS, i] == EXITED or ipred[k, I_STATUS, j] == EXITED:
                continue
            ds_k = ds_table
            if side_on:
                side_k = side_by_side(ipred[k], i, j, sp)
                if side_k != SIDE_NONE:
                    ds_k = side_gap_d_safe(side_k, fs[F_PHI, i], fs[F_PHI, j], sp)
            margin = CUT_SIGMAS * s_bound[k] if ch else 0.0
            dx = fpred[k, F_X, i] - fpred[k, F_X, j]
            dy = fpred[k, F_Y, i] - fpred[k, F_Y, j]
            if math.sqrt(dx * dx + dy * dy) - reach >= ds_k + margin:
                continue
            ca = _corners(corners, have_c, fpred, k, i, sp)
            dk = corners_distance(ca, _corners(corners, have_c, fpred, k, j, sp))
            acc += rho_one(dk, ds_k) / (1.0 + k)
            if not ch:
                continue
            vh = _position_variances(var, have_v, fpred, ipred, k, j, sp, cov)
            c_k = collision_probability_one(
                ca, fpred[k, F_X, i], fpred[k, F_Y, i], fpred[k, F_X, j], fpred[k, F_Y, j],
                fpred[k, F_PSI, j], fpred[k, F_PSI, j] + fpred[k, F_PHI, j], dk, vh[0],
                vh[1], vh[2], fpred[k, F_V, j], ds_k, k * sp[S_DT], sp, scratch)
            c_max = max(c_max, c_k)
        r_temp = acc / horizon
        out[ROW_D, p] = d0
        out[ROW_D_SAFE, p] = ds
        out[ROW_R_INST, p] = r_inst
        out[ROW_R_TEMP, p] = r_temp
        if ch:
            out[ROW_C_IH, p] = c_max
            out[ROW_Q, p] = sp[S_W1_CH] * r_inst + sp[S_W2_CH] * r_temp + sp[S_W3_CH] * c_max
            out[ROW_THRESHOLD, p] = sp[S_QTH_CH]
        else:
            out[ROW_C_IH, p] = math.nan
            out[ROW_Q, p] = sp[S_W1_CC] * r_inst + sp[S_W2_CC] * r_temp
            out[ROW_THRESHOLD, p] = sp[S_QTH_CC]
        out[ROW_VIOLATED, p] = 1.0 if out[ROW_Q, p] > out[ROW_THRESHOLD, p] else 0.0


@njit(cache=True)
def _pair_values(fs: np.ndarray, ins: np.ndarray, fpred: np.ndarray, ipred: np.ndarray,
                 idx: np.ndarray, conflicts: np.ndarray, sp: np.ndarray) -> np.ndarray:
    """``[N_PAIR_ROWS, P]`` rows of the pairs ``idx`` (:func:`_pair_rows` with its work arrays)."""
    n_v = fs.shape[1]
    horizon = fpred.shape[0] - 1
    out = np.empty((N_PAIR_ROWS, idx.shape[1]))
    _pair_rows(fs, ins, fpred, ipred, idx, conflicts, sp, np.empty((horizon + 1, n_v, 4, 2)),
               np.zeros((horizon + 1, n_v), dtype=np.bool_), np.empty((horizon + 1, n_v, 3)),
               np.zeros((horizon + 1, n_v), dtype=np.bool_), np.empty((5, 5)),
               np.empty((20, 2)), out)
    return out


@njit(cache=True)
def _c2b_distance(fs: np.ndarray, drivable: np.ndarray, fillets: np.ndarray, sp: np.ndarray,
                  ring_lo: float, ring_hi: float, edges: np.ndarray, v: int) -> float:
    """``d_c2b`` of the footprint of vehicle ``v`` [m] (``boundary_edges`` given)."""
    return footprint_boundary_distance_to(drivable, fillets, ring_lo, ring_hi, edges,
                                          fs[F_X, v], fs[F_Y, v], fs[F_PSI, v], sp[S_LEN],
                                          sp[S_WID])


@njit(cache=True)
def _own_c2b(fs: np.ndarray, ins: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
             sp: np.ndarray, slot: int) -> float:
    """``d_c2b`` of the vehicle in ``slot`` [m], ``nan`` unless it is active."""
    if ins[I_STATUS, slot] != ACTIVE:
        return math.nan
    ring_lo, ring_hi, edges = boundary_edges(drivable, fillets)
    return _c2b_distance(fs, drivable, fillets, sp, ring_lo, ring_hi, edges, slot)


@njit(cache=True)
def assess_from_prediction(fs: np.ndarray, ins: np.ndarray, fpred: np.ndarray,
                           ipred: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
                           fillets: np.ndarray, sp: np.ndarray) -> tuple:
    """:func:`assess_kernel` of the state ``fs, ins`` given its nominal prediction.

    ``fpred, ipred``: ``predict_kernel`` of that state over the horizon (a caller that needs
    the prediction for more than one assessment makes it once).
    """
    return assess_rest_from_prediction(fs, ins, fpred, ipred, conflicts, drivable, fillets, sp,
                                       -1, np.empty((N_PAIR_ROWS, 0)), math.nan)


@njit(cache=True)
def assess_rest_from_prediction(fs: np.ndarray, ins: np.ndarray, fpred: np.ndarray,
                                ipred: np.ndarray, conflicts: np.ndarray,
                                drivable: np.ndarray, fillets: np.ndarray, sp: np.ndarray,
                                slot: int, own_out: np.ndarray, own_c2b: float) -> tuple:
    """:func:`assess_from_prediction` with one vehicle's part known already.

    ``own_out`` and ``own_c2b``: :func:`assess_vehicle_from_prediction`'s rows and C2B
    distance of the vehicle in ``slot`` on the same state and prediction (``slot < 0``:
    none known); only the other pairs and distances are computed, so a vehicle judged first
    is not assessed twice. Works on borrowed views of its arrays
    (:mod:`roundabout_env.borrow`).
    """
    fs, ins, fpred, ipred, conflicts, drivable, fillets, sp, own_out = borrow(
        (fs, ins, fpred, ipred, conflicts, drivable, fillets, sp, own_out))
    n_v = fs.shape[1]
    idx = _pairs(ins, -1, True)
    if slot < 0:
        out = _pair_values(fs, ins, fpred, ipred, idx, conflicts, sp)
    else:
        rest = _pair_values(fs, ins, fpred, ipred, _pairs(ins, slot, False), conflicts, sp)
        out = np.empty((N_PAIR_ROWS, idx.shape[1]))
        n_own = n_rest = 0
        for p in range(idx.shape[1]):  # both parts keep the assessment order
            if idx[0, p] == slot or idx[1, p] == slot:
                out[:, p] = own_out[:, n_own]
                n_own += 1
            else:
                out[:, p] = rest[:, n_rest]
                n_rest += 1
    veh = np.zeros((2, n_v))
    ring_lo, ring_hi, edges = boundary_edges(drivable, fillets)
    n_a = 0
    for v in range(n_v):
        veh[0, v] = math.nan
        if ins[I_STATUS, v] == ACTIVE:
            veh[0, v] = own_c2b if v == slot else _c2b_distance(fs, drivable, fillets, sp,
                                                                 ring_lo, ring_hi, edges, v)
            veh[1, v] = c2b_penalty_one(veh[0, v], sp)
            if ins[I_IS_CAV, v] == 1:
                n_a += 1
    cavs = np.zeros((3, n_a), dtype=np.int64)
    n_a = 0
    for v in range(n_v):
        if ins[I_STATUS, v] != ACTIVE or ins[I_IS_CAV, v] != 1:
            continue
        cavs[0, n_a] = v
        cavs[1, n_a] = ins[I_AGENT, v]
        if veh[0, v] <= sp[S_C2B_MIN]:
            cavs[2, n_a] |= FAIL_C2B
        for p in range(idx.shape[1]):
            if out[ROW_VIOLATED, p] != 0.0 and (idx[0, p] == v or idx[1, p] == v):
                cavs[2, n_a] |= FAIL_CH if idx[2, p] == KIND_C2H else FAIL_CC
        n_a += 1
    return idx, out, veh, cavs


@njit(cache=True)
def assess_kernel(fs: np.ndarray, ins: np.ndarray, t0: float, seg: np.ndarray,
                  merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                  drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                  kp: np.ndarray, sp: np.ndarray, horizon: int) -> tuple:
    """Kernel of :func:`assess`: the four packed arrays of :class:`SafetyReport`."""
    fpred, ipred = predict_kernel(fs, ins, t0, seg, merge_theta, diverge_theta, conflicts,
                                  drivable, fillets, ring_radius, kp, horizon)
    return assess_from_prediction(fs, ins, fpred, ipred, conflicts, drivable, fillets, sp)


@njit(cache=True)
def assess_vehicle_from_prediction(fs: np.ndarray, ins: np.ndarray, fpred: np.ndarray,
                                   ipred: np.ndarray, conflicts: np.ndarray,
                                   drivable: np.ndarray, fillets: np.ndarray, sp: np.ndarray,
                                   slot: int) -> tuple:
    """:func:`assess_vehicle_kernel` given the state's nominal prediction ``fpred, ipred``."""
    fs, ins, fpred, ipred, conflicts, drivable, fillets, sp = borrow(
        (fs, ins, fpred, ipred, conflicts, drivable, fillets, sp))
    idx = _pairs(ins, slot, True)
    out = _pair_values(fs, ins, fpred, ipred, idx, conflicts, sp)
    return idx, out, _own_c2b(fs, ins, drivable, fillets, sp, slot)


@njit(cache=True)
def assess_vehicle_kernel(fs: np.ndarray, ins: np.ndarray, t0: float, seg: np.ndarray,
                          merge_theta: np.ndarray, diverge_theta: np.ndarray,
                          conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                          ring_radius: np.ndarray, kp: np.ndarray, sp: np.ndarray, horizon: int,
                          slot: int) -> tuple:
    """:func:`assess_kernel` for one vehicle: its pairs and its C2B distance only.

    The rows of each pair and the distance are those :func:`assess_kernel` gives (every
    pair is computed alone), for a fraction of its cost when one vehicle's verdict is all
    that is needed (the planners' fallbacks and the shield); without a pair there is no
    prediction.

    Args:
        fs: ``[N_FLOAT, V]`` float state.
        ins: ``[N_INT, V]`` int state.
        t0: time [s].
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: kernel vector with the HDV noise off.
        sp: safety vector.
        horizon: prediction horizon [steps].
        slot: the vehicle.

    Returns:
        ``(idx [3, P], out [N_PAIR_ROWS, P], d_c2b)``: the vehicle's assessed pairs, their
        rows, and its C2B distance [m] (``nan`` unless it is active).
    """
    idx = _pairs(ins, slot, True)
    if idx.shape[1] == 0:
        out = np.empty((N_PAIR_ROWS, 0))
    else:
        fpred, ipred = predict_kernel(fs, ins, t0, seg, merge_theta, diverge_theta, conflicts,
                                      drivable, fillets, ring_radius, kp, horizon)
        out = _pair_values(fs, ins, fpred, ipred, idx, conflicts, sp)
    return idx, out, _own_c2b(fs, ins, drivable, fillets, sp, slot)


def assess(snapshot_or_state: Any, params: Params | None = None) -> SafetyReport:
    """Safety assessment of a world state (paper Sec. III-B; module docstring).

    Args:
        snapshot_or_state: a :class:`~roundabout_env.env.Snapshot` (its ``state`` and
            ``params`` are used) or a :class:`~roundabout_env.state.WorldState`.
        params: world parameters; required with a bare state, overrides a snapshot's.

    Returns:
        The :class:`SafetyReport`.

    Raises:
        ValueError: a bare state without ``params``.
    """
    state: WorldState = getattr(snapshot_or_state, "state", snapshot_or_state)
    if params is None:
        params = getattr(snapshot_or_state, "params", None)
        if params is None:
            raise ValueError("assess(state) needs params (or pass a Snapshot)")
    return SafetyReport(*assess_kernel(
        state.f, state.i, state.t, *params.geometry.kernel_arrays, nominal_kernel(params),
        safety_vector(params), params.safety.horizon))
