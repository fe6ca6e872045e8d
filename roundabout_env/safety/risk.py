"""Distance-based risk terms of the safety assessment (paper Sec. III-B, Table II).

One scalar ``@njit`` kernel per quantity (``*_one``), used by :func:`roundabout_env.safety.
assess` and, looped over pairs, by the vectorised public functions here. Arrays are ``[P]``
over vehicle pairs or ``[V]`` over vehicles; lengths in [m], speeds in [m/s], angles in
[rad].

Zones (factor ``alpha_z``): every merge or crossing point of ``geometry.conflicts`` is one
conflict zone, the disc of radius ``zone_radius`` about it; the interaction area
``Omega_int`` is the ring annulus ``r_island <= r <= r_outer`` (the drivable ring). A vehicle
is in a zone when its centre is. ``alpha_z = 1 + (number of zones both vehicles are in)``; the
discs of an arm's two merges overlap, so a pair between them counts both. With
``SafetyConfig.zone_factor = False`` no vehicle is in any zone (``alpha_z = 1``).

Side by side (options, off by default): with ``SafetyConfig.parallel_lane_d_safe > 0`` two
vehicles in the two lanes of one section, and with ``SafetyConfig.opposite_lane_d_safe > 0``
one on an arm's entry and one on its exit (:func:`side_by_side`), get
:func:`side_gap_d_safe` in place of Table II's ``d_safe``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from roundabout_env.config import Params
from roundabout_env.geometry import (
    CF_X,
    CF_Y,
    ENTRY_ARC,
    ENTRY_LINE,
    RING,
    boundary_edges,
    footprint_boundary_distance_to,
    wrap_pi,
)
from roundabout_env.safety.params import (
    S_BETA_C2B,
    S_BETA_L,
    S_BETA_PHI,
    S_BETA_V,
    S_C2B_MIN,
    S_C2B_SAFE,
    S_D_MIN,
    S_KAPPA_V,
    S_OPP_D_SAFE,
    S_PAR_D_SAFE,
    S_R_ISLAND,
    S_R_OUTER,
    S_V_REF,
    S_W1_CC,
    S_W1_CH,
    S_W2_CC,
    S_W2_CH,
    S_W3_CH,
    S_ZONE_ON,
    S_ZONE_R,
    safety_vector,
)
from roundabout_env.shapes import rect_distance
from roundabout_env.state import I_ARM_IN, I_ARM_OUT, I_LANE, I_STAGE

INT_ZONE_BIT = 62
"""Bit of ``Omega_int`` in a zone mask; bit ``c`` is conflict point ``c``."""


@njit(cache=True)
def zone_mask_one(x: float, y: float, conflicts: np.ndarray, sp: np.ndarray) -> int:
    """Bitmask of the zones containing the point ``(x, y)`` (see the module docstring).

    Empty when the zone factor is off (``SafetyConfig.zone_factor``).
    """
    if sp[S_ZONE_ON] == 0.0:
        return 0
    mask = 0
    r2 = sp[S_ZONE_R] * sp[S_ZONE_R]
    for c in range(conflicts.shape[0]):
        dx = x - conflicts[c, CF_X]
        dy = y - conflicts[c, CF_Y]
        if dx * dx + dy * dy <= r2:
            mask |= 1 << c
    r = math.sqrt(x * x + y * y)
    if sp[S_R_ISLAND] <= r <= sp[S_R_OUTER]:
        mask |= 1 << INT_ZONE_BIT
    return mask


@njit(cache=True)
def shared_zones_one(mask_i: int, mask_j: int) -> int:
    """Number of zones in both masks (``sum_Omega 1_Omega(s_i, s_j)``, Table II)."""
    both = mask_i & mask_j
    n = 0
    while both:
        both &= both - 1
        n += 1
    return n


@njit(cache=True)
def safe_distance_one(dv: float, dpsi: float, dlane: float, n_zones: int,
                      sp: np.ndarray) -> float:
    """``d_safe`` of one pair (eq. eq:dsafe with the factors of Table II) [m].

    ``max(d_min, kappa_v |dv|) * (1 + beta_v |dv| / v_ref) * (1 + beta_phi |dpsi| / pi)
    * (1 + beta_l |dlane|) * (1 + n_zones)``.
    """
    adv = abs(dv)
    base = max(sp[S_D_MIN], sp[S_KAPPA_V] * adv)
    alpha_v = 1.0 + sp[S_BETA_V] * adv / sp[S_V_REF]
    alpha_phi = 1.0 + sp[S_BETA_PHI] * abs(dpsi) / math.pi
    alpha_l = 1.0 + sp[S_BETA_L] * abs(dlane)
    return base * alpha_v * alpha_phi * alpha_l * (1.0 + n_zones)


SIDE_NONE = 0
""":func:`side_by_side`: Table II's ``d_safe``."""
SIDE_PARALLEL = 1
""":func:`side_by_side`: the two lanes of one section (``parallel_lane_d_safe``)."""
SIDE_OPPOSITE = 2
""":func:`side_by_side`: one arm's entry and exit (``opposite_lane_d_safe``)."""


@njit(cache=True)
def side_by_side(ins: np.ndarray, i: int, j: int, sp: np.ndarray) -> int:
    """Whether vehicles ``i`` and ``j`` of ``ins [N_INT, V]`` get a side-gap ``d_safe``.

    ``SIDE_PARALLEL`` when ``SafetyConfig.parallel_lane_d_safe > 0`` and the two are in
    different lanes of one section: both on the ring, or both on the entry line (entry arc)
    of one arm, or on the exit arc (exit line) of one arm; the two lanes of a section run
    side by side. ``SIDE_OPPOSITE`` when ``SafetyConfig.opposite_lane_d_safe > 0`` and one is
    on an arm's entry line or entry arc, the other on the same arm's exit arc or exit line,
    in any lanes: side by side, opposite ways. ``SIDE_NONE`` otherwise.
    """
    stage_i = ins[I_STAGE, i]
    stage_j = ins[I_STAGE, j]
    if sp[S_OPP_D_SAFE] > 0.0 and stage_i != RING and stage_j != RING:
        entering_i = stage_i in (ENTRY_LINE, ENTRY_ARC)
        if entering_i != (stage_j in (ENTRY_LINE, ENTRY_ARC)):
            arm_i = ins[I_ARM_IN, i] if entering_i else ins[I_ARM_OUT, i]
            arm_j = ins[I_ARM_OUT, j] if entering_i else ins[I_ARM_IN, j]
            return SIDE_OPPOSITE if arm_i == arm_j else SIDE_NONE
    if sp[S_PAR_D_SAFE] <= 0.0 or ins[I_LANE, i] == ins[I_LANE, j] or stage_i != stage_j:
        return SIDE_NONE
    if stage_i == RING:
        return SIDE_PARALLEL
    if stage_i in (ENTRY_LINE, ENTRY_ARC):
        same_arm = ins[I_ARM_IN, i] == ins[I_ARM_IN, j]
    else:
        same_arm = ins[I_ARM_OUT, i] == ins[I_ARM_OUT, j]
    return SIDE_PARALLEL if same_arm else SIDE_NONE


@njit(cache=True)
def side_gap_d_safe(side: int, phi_i: float, phi_j: float, sp: np.ndarray) -> float:
    """``d_safe`` of a pair that :func:`side_by_side` finds side by side (``side``) [m].

    ``SIDE_PARALLEL``: ``parallel_lane_d_safe * (1 + beta_phi |phi_i - phi_j| / pi)``;
    ``SIDE_OPPOSITE``: ``opposite_lane_d_safe * (1 + beta_phi |phi_i + phi_j| / pi)``. ``phi``
    is the heading relative to each one's lane [rad], so the angle in the factor is the one
    at which the two close or open their side gap (the world heading difference is their
    angular separation on the ring, or pi for opposite lanes; on opposite lanes each has the
    other on its left, so both turning left closes the gap). Their speed difference runs
    along the lanes and does not close it.
    """
    if side == SIDE_OPPOSITE:
        return sp[S_OPP_D_SAFE] * (1.0 + sp[S_BETA_PHI] * abs(phi_i + phi_j) / math.pi)
    return sp[S_PAR_D_SAFE] * (1.0 + sp[S_BETA_PHI] * abs(phi_i - phi_j) / math.pi)


@njit(cache=True)
def instantaneous_risk_one(d: float, d_safe: float, dv: float, v_max: float) -> float:
    """``r_inst = exp((d_safe - d) / d_safe) (1 + |dv| / v_max)`` (eq. eq:risk_inst) [-]."""
    return math.exp((d_safe - d) / d_safe) * (1.0 + abs(dv) / v_max)


@njit(cache=True)
def rho_one(d: float, d_safe: float) -> float:
    """``rho(d, d_safe) = max(0, 1 - d / d_safe)^2`` (eq. eq:risk_temp) [-]."""
    x = max(0.0, 1.0 - d / d_safe)
    return x * x


@njit(cache=True)
def c2b_penalty_one(d: float, sp: np.ndarray) -> float:
    """``phi_c2b`` (eq. dc2b) with ``c2b_min`` for the printed ``d_min`` [-].

    ``-inf`` for ``d <= c2b_min``; ``-beta (c2b_min / d)^2`` up to ``c2b_safe``; 0 above.
    """
    lo = sp[S_C2B_MIN]
    if d <= lo:
        return -math.inf
    if d <= sp[S_C2B_SAFE]:
        return -sp[S_BETA_C2B] * (lo / d) ** 2
    return 0.0


@njit(cache=True)
def _pair_distance_kernel(xi: np.ndarray, yi: np.ndarray, pi: np.ndarray, xj: np.ndarray,
                          yj: np.ndarray, pj: np.ndarray, length: float,
                          width: float) -> np.ndarray:
    out = np.empty(xi.shape[0])
    for p in range(xi.shape[0]):
        out[p] = rect_distance(xi[p], yi[p], pi[p], xj[p], yj[p], pj[p], length, width)
    return out


@njit(cache=True)
def _zone_count_kernel(xi: np.ndarray, yi: np.ndarray, xj: np.ndarray, yj: np.ndarray,
                       conflicts: np.ndarray, sp: np.ndarray) -> np.ndarray:
    out = np.empty(xi.shape[0], dtype=np.int64)
    for p in range(xi.shape[0]):
        out[p] = shared_zones_one(zone_mask_one(xi[p], yi[p], conflicts, sp),
                                  zone_mask_one(xj[p], yj[p], conflicts, sp))
    return out


@njit(cache=True)
def _safe_distance_kernel(vi: np.ndarray, vj: np.ndarray, psi_i: np.ndarray,
                          psi_j: np.ndarray, li: np.ndarray, lj: np.ndarray,
                          nz: np.ndarray, sp: np.ndarray) -> np.ndarray:
    out = np.empty(vi.shape[0])
    for p in range(vi.shape[0]):
        out[p] = safe_distance_one(vi[p] - vj[p], wrap_pi(psi_i[p] - psi_j[p]),
                                   li[p] - lj[p], nz[p], sp)
    return out


@njit(cache=True)
def _inst_risk_kernel(d: np.ndarray, ds: np.ndarray, vi: np.ndarray, vj: np.ndarray,
                      v_max: float) -> np.ndarray:
    out = np.empty(d.shape[0])
    for p in range(d.shape[0]):
        out[p] = instantaneous_risk_one(d[p], ds[p], vi[p] - vj[p], v_max)
    return out


@njit(cache=True)
def _temporal_risk_kernel(d_pred: np.ndarray, ds: np.ndarray) -> np.ndarray:
    n_t = d_pred.shape[0]
    out = np.zeros(d_pred.shape[1])
    for p in range(d_pred.shape[1]):
        acc = 0.0
        for t in range(n_t):
            if not math.isnan(d_pred[t, p]):
                acc += rho_one(d_pred[t, p], ds[p]) / (2.0 + t)
        out[p] = acc / n_t
    return out


@njit(cache=True)
def _c2b_kernel(x: np.ndarray, y: np.ndarray, psi: np.ndarray, drivable: np.ndarray,
                fillets: np.ndarray, length: float, width: float) -> np.ndarray:
    out = np.empty(x.shape[0])
    ring_lo, ring_hi, edges = boundary_edges(drivable, fillets)
    for v in range(x.shape[0]):
        out[v] = footprint_boundary_distance_to(drivable, fillets, ring_lo, ring_hi, edges,
                                                x[v], y[v], psi[v], length, width)
    return out


@njit(cache=True)
def _c2b_penalty_kernel(d: np.ndarray, sp: np.ndarray) -> np.ndarray:
    out = np.empty(d.shape[0])
    for v in range(d.shape[0]):
        out[v] = c2b_penalty_one(d[v], sp)
    return out


def _f(a: object) -> np.ndarray:
    return np.atleast_1d(np.ascontiguousarray(a, dtype=np.float64))


def pair_distance(x_i: np.ndarray, y_i: np.ndarray, psi_i: np.ndarray, x_j: np.ndarray,
                  y_j: np.ndarray, psi_j: np.ndarray, params: Params) -> np.ndarray:
    """Exact minimum distance ``d(s_i, s_j)`` between vehicle footprints (eq. eq5_roundabout).

    The exact rectangle distance of :func:`roundabout_env.shapes.rect_distance`, 0 when they
    overlap (the printed minimum over vertex pairs overestimates it; docs/design.md, "Departures
    from the printed paper: Safety assessment").

    Args:
        x_i: ``[P]`` centre x of the first vehicles [m].
        y_i: ``[P]`` centre y [m].
        psi_i: ``[P]`` world heading [rad].
        x_j: ``[P]`` centre x of the second vehicles [m].
        y_j: ``[P]`` centre y [m].
        psi_j: ``[P]`` world heading [rad].
        params: world parameters (footprint size).

    Returns:
        ``[P]`` distances [m].
    """
    veh = params.vehicle
    return _pair_distance_kernel(_f(x_i), _f(y_i), _f(psi_i), _f(x_j), _f(y_j), _f(psi_j),
                                 veh.length, veh.width)


def zone_count(x_i: np.ndarray, y_i: np.ndarray, x_j: np.ndarray, y_j: np.ndarray,
               params: Params) -> np.ndarray:
    """Number of zones ``Omega`` both vehicles of each pair are in (Table II, ``alpha_z``).

    Zones are defined in the module docstring.

    Args:
        x_i: ``[P]`` centre x of the first vehicles [m].
        y_i: ``[P]`` centre y [m].
        x_j: ``[P]`` centre x of the second vehicles [m].
        y_j: ``[P]`` centre y [m].
        params: world parameters.

    Returns:
        ``[P]`` int64 counts.
    """
    return _zone_count_kernel(_f(x_i), _f(y_i), _f(x_j), _f(y_j), params.geometry.conflicts,
                              safety_vector(params))


def safe_distance(v_i: np.ndarray, v_j: np.ndarray, psi_i: np.ndarray, psi_j: np.ndarray,
                  lane_i: np.ndarray, lane_j: np.ndarray, n_zones: np.ndarray,
                  params: Params) -> np.ndarray:
    """Adaptive safe distance ``d_safe`` (eq. eq:dsafe, Table II).

    ``d_safe = max(d_min, kappa_v |dv|) alpha_v alpha_phi alpha_l alpha_z`` with
    ``dv = v_i - v_j`` (the printed speed difference), ``alpha_v = 1 + beta_v |dv| / v_ref``,
    ``alpha_phi = 1 + beta_phi |dpsi| / pi`` where ``dpsi`` is the world heading difference
    wrapped to ``[-pi, pi)`` (so crossing movements count, which relative-to-lane headings
    would miss), ``alpha_l = 1 + beta_l |l_i - l_j|`` and ``alpha_z = 1 + n_zones``.

    Args:
        v_i: ``[P]`` speed of the first vehicles [m/s].
        v_j: ``[P]`` speed of the second vehicles [m/s].
        psi_i: ``[P]`` world heading of the first vehicles [rad].
        psi_j: ``[P]`` world heading of the second vehicles [rad].
        lane_i: ``[P]`` lane index ``l`` in ``{0, 1}`` of the first vehicles.
        lane_j: ``[P]`` lane index of the second vehicles.
        n_zones: ``[P]`` zones both are in (:func:`zone_count`).
        params: world parameters.

    Returns:
        ``[P]`` safe distances [m].
    """
    return _safe_distance_kernel(_f(v_i), _f(v_j), _f(psi_i), _f(psi_j), _f(lane_i),
                                 _f(lane_j), np.atleast_1d(np.asarray(n_zones, dtype=np.int64)),
                                 safety_vector(params))


def instantaneous_risk(d: np.ndarray, d_safe: np.ndarray, v_i: np.ndarray, v_j: np.ndarray,
                       params: Params) -> np.ndarray:
    """Instantaneous risk ``r_inst`` (eq. eq:risk_inst).

    ``r_inst = exp((d_safe - d) / d_safe) (1 + |v_i - v_j| / v_max)`` with ``d`` the current
    distance (the printed ``d_min`` in the exponent is a notation clash; docs/design.md,
    "Departures from the printed paper: Safety assessment"): ``e (1 + ...)`` at contact, ``1 +
    |dv| / v_max`` at ``d = d_safe``, tending to 0 far away.

    Args:
        d: ``[P]`` current distances [m].
        d_safe: ``[P]`` safe distances [m].
        v_i: ``[P]`` speed of the first vehicles [m/s].
        v_j: ``[P]`` speed of the second vehicles [m/s].
        params: world parameters (``v_max``).

    Returns:
        ``[P]`` risks [-].
    """
    return _inst_risk_kernel(_f(d), _f(d_safe), _f(v_i), _f(v_j), params.dynamics.v_max)


def temporal_risk(d_pred: np.ndarray, d_safe: np.ndarray) -> np.ndarray:
    """Temporal risk ``R_T`` (eq. eq:risk_temp).

    ``R_T = (1 / T) sum_{t=1..T} rho(d_t, d_safe) / (1 + t)``, ``rho = max(0, 1 - d /
    d_safe)^2``, ``t`` the step index of the prediction and ``d_safe`` the pair's current safe
    distance. A ``nan`` distance (a vehicle that has left the map) contributes 0.

    Args:
        d_pred: ``[T, P]`` predicted distances at steps ``t = 1 .. T`` [m].
        d_safe: ``[P]`` safe distances [m].

    Returns:
        ``[P]`` risks [-], at most ``(H_{T+1} - 1) / T`` (0.2286 for ``T = 8``).
    """
    d_pred = np.ascontiguousarray(d_pred, dtype=np.float64)
    if d_pred.ndim != 2:
        raise ValueError(f"d_pred must be [T, P], got shape {d_pred.shape}")
    return _temporal_risk_kernel(d_pred, _f(d_safe))


def c2b_distance(x: np.ndarray, y: np.ndarray, psi: np.ndarray, params: Params) -> np.ndarray:
    """C2B distance ``d_c2b`` (eq. dc2b): footprint to the drivable-area boundary.

    The exact :func:`roundabout_env.geometry.footprint_boundary_distance` (island, outer ring
    edge, arm edges and curb fillets; 0 once any part of the footprint is off the road).

    Args:
        x: ``[V]`` centre x [m].
        y: ``[V]`` centre y [m].
        psi: ``[V]`` world heading [rad].
        params: world parameters.

    Returns:
        ``[V]`` distances [m].
    """
    geo, veh = params.geometry, params.vehicle
    return _c2b_kernel(_f(x), _f(y), _f(psi), geo.drivable, geo.fillets, veh.length,
                       veh.width)


def c2b_penalty(d: np.ndarray, params: Params) -> np.ndarray:
    """C2B penalty ``phi_c2b`` (eq. dc2b), with ``c2b_min`` in place of the printed ``d_min``.

    ``-inf`` for ``d <= c2b_min``, ``-beta_c2b (c2b_min / d)^2`` for ``c2b_min < d <=
    c2b_safe``, 0 above (see :class:`~roundabout_env.config.SafetyConfig` for why not
    ``d_min``).

    Args:
        d: ``[V]`` C2B distances [m].
        params: world parameters.

    Returns:
        ``[V]`` penalties ``<= 0`` [-].
    """
    return _c2b_penalty_kernel(_f(d), safety_vector(params))


def q_cc(r_inst: np.ndarray, r_temp: np.ndarray, params: Params) -> np.ndarray:
    """C2C risk ``Q_cc = w1_cc r_inst + w2_cc R_T`` (eq. qc2c).

    Args:
        r_inst: ``[P]`` instantaneous risks [-].
        r_temp: ``[P]`` temporal risks [-].
        params: world parameters (weights).

    Returns:
        ``[P]`` risks [-].
    """
    sp = safety_vector(params)
    return sp[S_W1_CC] * _f(r_inst) + sp[S_W2_CC] * _f(r_temp)


def q_ch(r_inst: np.ndarray, r_temp: np.ndarray, c_ih: np.ndarray,
         params: Params) -> np.ndarray:
    """C2H risk ``Q_ch = w1_ch r_inst + w2_ch R_T + w3_ch C_ih`` (eq. qc2h).

    Args:
        r_inst: ``[P]`` instantaneous risks [-].
        r_temp: ``[P]`` temporal risks [-].
        c_ih: ``[P]`` collision probabilities [-].
        params: world parameters (weights).

    Returns:
        ``[P]`` risks [-].
    """
    sp = safety_vector(params)
    return sp[S_W1_CH] * _f(r_inst) + sp[S_W2_CH] * _f(r_temp) + sp[S_W3_CH] * _f(c_ih)

