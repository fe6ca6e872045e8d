"""The packed parameter vector of the safety kernels, and the nominal-prediction parameters.

:func:`safety_vector` packs :class:`~roundabout_env.config.SafetyConfig` with the few road,
vehicle, dynamics and HDV values the safety kernels read, and the HDV covariance tables of
:func:`covariance_tables` and :func:`exit_factor_table` (built from the world's noise model:
``sigma_accel``, ``sigma_yaw``, the ``v`` and ``phi`` entries of ``M_lane`` and the exit
amplification ``(xi, sigma_exit)`` of :class:`~roundabout_env.config.HdvConfig`, the IDM and
the lane keeper, so the prediction covariance and the simulated HDV noise are one model).
:func:`nominal_kernel` is the kernel vector of the same world with the HDV noise off, for
the nominal prediction ``f_IDM``. Both are cached per
:class:`~roundabout_env.config.Params` instance (by identity: hashing the nested config on
every call would cost more than an assessment).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.polynomial.hermite_e import hermegauss

from roundabout_env.config import Params, apply_overrides
from roundabout_env.hdv import exit_proximity

_NAMES = (
    "d_min", "kappa_v", "beta_v", "beta_phi", "beta_l", "v_ref", "v_max", "zone_radius",
    "w1_cc", "w2_cc", "w1_ch", "w2_ch", "w3_ch", "q_th_cc", "q_th_ch", "beta_c2b", "c2b_min",
    "c2b_safe", "sigma_v", "exit_gain", "exit_sigma", "dt", "length", "width", "r_island",
    "r_outer", "ring_radius_0", "ring_radius_1", "v_nominal", "deterministic", "zone_factor",
    "parallel_lane_d_safe", "opposite_lane_d_safe", "cov_at", "cov_steps", "exit_at",
)
S_D_MIN, S_KAPPA_V, S_BETA_V, S_BETA_PHI, S_BETA_L, S_V_REF, S_V_MAX, S_ZONE_R, S_W1_CC, \
    S_W2_CC, S_W1_CH, S_W2_CH, S_W3_CH, S_QTH_CC, S_QTH_CH, S_BETA_C2B, S_C2B_MIN, \
    S_C2B_SAFE, S_SIG_V, S_EXIT_GAIN, S_EXIT_SIGMA, S_DT, S_LEN, S_WID, S_R_ISLAND, \
    S_R_OUTER, S_RING_R0, S_RING_R1, S_V_NOM, S_DETERMINISTIC, S_ZONE_ON, S_PAR_D_SAFE, \
    S_OPP_D_SAFE, S_COV_AT, S_COV_N, S_EXIT_AT = range(len(_NAMES))
S_GH_N = len(_NAMES)  # number K of Gauss-Hermite nodes (``ch_samples``)
S_GH = S_GH_N + 1  # K nodes x_k, then K weights w_k: E[f(X)] ~ sum_k w_k f(x_k), X ~ N(0, 1)
# From index ``S_COV_AT`` on: one covariance block per lane (:func:`covariance_tables`); from
# ``S_EXIT_AT`` on: ``EXIT_NODES + 1`` values of ``M_exit^2`` (:func:`exit_factor_table`).

# A row of a covariance table: the entries of ``Cov(e, s, v, phi)`` the linearised step can
# make non-zero (speed noise never reaches ``e`` or ``phi``, so ``(e, v)`` and ``(v, phi)``
# stay 0).
C_EE, C_ES, C_EP, C_SS, C_SV, C_SP, C_VV, C_PP = range(8)
COV_ROW = 8
COV_HEAD = 18
"""Per lane, before the rows: the step matrix ``A [4, 4]`` (row-major), ``q_v``, ``q_phi``."""
EXIT_NODES = 512
"""Intervals of the ``M_exit^2`` table over one exit spacing ``[0, pi / 2]`` (linear
interpolation; relative error about ``1e-5`` with ``sigma_exit = 0.25 rad``) [-]."""
COV_TABLE_TIME = 12.0
"""Tabulated prediction horizon [s] (the HDV uncertainty figure's); beyond it
:func:`roundabout_env.safety.prediction.covariance_one` propagates from the last row."""


def step_matrix(dt: float, v: float, radius: float, feedback: float, t_lat: float,
                t_head: float) -> np.ndarray:
    """The world's step linearised on a ring lane, over the deviations ``(e, s, v, phi)``.

    ``e' = e + dt v phi``, ``s' = s + dt v_dev - dt (v / R) e`` (``ds = v cos(phi) / (1 + e /
    R) dt``), ``v' = (1 - dt c) v_dev`` (free-road IDM, ``c = delta a / v0`` at ``v = v0``),
    ``phi' = phi + dt (-e / (T_lat v) - phi) / T_head`` (the lane keeper).

    Args:
        dt: step [s].
        v: nominal speed [m/s].
        radius: ring lane radius ``R_l`` [m].
        feedback: IDM speed feedback ``c`` [1/s].
        t_lat: lane keeper lateral time constant [s].
        t_head: lane keeper heading time constant [s].

    Returns:
        ``A [4, 4]``: the deviations after the step are ``A`` times those before it.
    """
    v_lk = max(v, 0.5)
    return np.array([
        [1.0, 0.0, 0.0, dt * v],
        [-dt * v / radius, 1.0, dt, 0.0],
        [0.0, 0.0, 1.0 - dt * feedback, 0.0],
        [-dt / (t_head * t_lat * v_lk), 0.0, 0.0, 1.0 - dt / t_head],
    ])


@njit(cache=True)
def propagate_covariance(c: np.ndarray, a: np.ndarray, q_v: float, q_phi: float,
                         steps: int) -> None:
    """``c <- A c A^T + diag(0, 0, q_v, q_phi)``, ``steps`` times, in place.

    Args:
        c: ``[4, 4]`` covariance of ``(e [m], s [m], v [m/s], phi [rad])``.
        a: ``[4, 4]`` step matrix (:func:`step_matrix`).
        q_v: speed variance one step of acceleration noise adds [m^2/s^2].
        q_phi: heading variance one step of heading-rate noise adds [rad^2].
        steps: number of steps.
    """
    ac = np.empty((4, 4))
    for _ in range(steps):
        for r in range(4):
            for k in range(4):
                acc = 0.0
                for m in range(4):
                    acc += a[r, m] * c[m, k]
                ac[r, k] = acc
        for r in range(4):
            for k in range(r, 4):
                acc = 0.0
                for m in range(4):
                    acc += ac[r, m] * a[k, m]
                c[r, k] = acc
                c[k, r] = acc
        c[2, 2] += q_v
        c[3, 3] += q_phi


def covariance_tables(params: Params) -> tuple[np.ndarray, int]:
    """The world's HDV noise on each ring lane, step by step, with ``M_exit = 1``.

    Per lane: the head (:func:`step_matrix` at ``v = v0_mean``, then ``q_v = (dt sigma_accel
    m_v)^2`` and ``q_phi = (dt sigma_yaw m_phi)^2`` with the lane's ``v`` and ``phi`` entries
    of ``M_lane``, or their means for ``uncertainty_model="lane_agnostic"``); then ``N`` rows
    ``K_m = A^(m-1) Q A^(m-1)T``, ``m = 1 .. N``, the covariance one step's noise adds ``m``
    steps later (``Q = diag(0, 0, q_v, q_phi)``); then ``N + 1`` rows ``C_n = sum_{m <= n}
    K_m``, ``n = 0 .. N``, the covariance after ``n`` steps. Rows hold ``C_EE .. C_PP``.

    Args:
        params: world parameters.

    Returns:
        ``(tables [2, 18 + 8 (2 N + 1)], N)``, ``N = max(horizon, ceil(12 s / dt))`` steps.
    """
    h, d = params.hdv, params.dynamics
    n_tab = max(params.safety.horizon, math.ceil(COV_TABLE_TIME / d.dt - 1e-9))
    m_v = [h.lane_mult_inner[2], h.lane_mult_outer[2]]
    m_phi = [h.lane_mult_inner[3], h.lane_mult_outer[3]]
    if params.safety.uncertainty_model == "lane_agnostic":
        m_v = [0.5 * (m_v[0] + m_v[1])] * 2
        m_phi = [0.5 * (m_phi[0] + m_phi[1])] * 2
    feedback = h.delta * h.accel / h.v0_mean
    out = np.zeros((2, COV_HEAD + COV_ROW * (2 * n_tab + 1)))
    for lane in (0, 1):
        a = step_matrix(d.dt, h.v0_mean, params.geometry.ring_radius[lane], feedback,
                        d.lk_lateral_time, d.lk_heading_time)
        q_v = (d.dt * h.sigma_accel * m_v[lane]) ** 2
        q_phi = (d.dt * h.sigma_yaw * m_phi[lane]) ** 2
        out[lane, :16] = a.ravel()
        out[lane, 16:COV_HEAD] = q_v, q_phi
        k = np.zeros((4, 4))
        k[2, 2] = q_v
        k[3, 3] = q_phi
        rows = out[lane, COV_HEAD:].reshape(2 * n_tab + 1, COV_ROW)
        for m in range(n_tab):
            if m:
                propagate_covariance(k, a, 0.0, 0.0, 1)
            rows[m] = k[0, 0], k[0, 1], k[0, 3], k[1, 1], k[1, 2], k[1, 3], k[2, 2], k[3, 3]
        rows[n_tab + 1:] = np.cumsum(rows[:n_tab], axis=0)
    return out, n_tab


def exit_factor_table(params: Params) -> np.ndarray:
    """``M_exit(theta)^2`` of the world's HDV noise at ``theta = j (pi / 2) / EXIT_NODES``.

    The exits are at the arm axes ``k pi / 2`` with one gain ``xi``, so ``M_exit`` has the
    period ``pi / 2`` (:func:`roundabout_env.hdv.exit_proximity`).

    Args:
        params: world parameters.

    Returns:
        ``[EXIT_NODES + 1]`` squared standard-deviation factors [-].
    """
    h = params.hdv
    theta = np.linspace(0.0, 0.5 * math.pi, EXIT_NODES + 1)
    return np.array([(1.0 + h.exit_gain * exit_proximity(x, h.exit_sigma)) ** 2
                     for x in theta])


_CACHE: dict[int, tuple[Params, np.ndarray, np.ndarray]] = {}
_CACHE_SIZE = 32


def _pack(params: Params) -> np.ndarray:
    s, h, geo = params.safety, params.hdv, params.geometry
    n_gh = s.ch_samples
    tables, n_tab = covariance_tables(params)
    exits = exit_factor_table(params)
    cov_at = S_GH + 2 * n_gh
    values = {name: getattr(s, name) for name in _NAMES if hasattr(s, name)}
    values.update(
        v_max=params.dynamics.v_max, exit_gain=h.exit_gain, exit_sigma=h.exit_sigma,
        dt=params.dynamics.dt, length=params.vehicle.length, width=params.vehicle.width,
        r_island=geo.drivable[0], r_outer=geo.drivable[1], ring_radius_0=geo.ring_radius[0],
        ring_radius_1=geo.ring_radius[1], v_nominal=h.v0_mean,
        deterministic=float(s.uncertainty_model == "deterministic"),
        zone_factor=float(s.zone_factor), cov_at=cov_at,
        cov_steps=n_tab, exit_at=cov_at + tables.size)
    gh_x, gh_w = hermegauss(n_gh)
    out = np.empty(cov_at + tables.size + exits.size)
    out[:len(_NAMES)] = [float(values[name]) for name in _NAMES]
    out[S_GH_N] = n_gh
    out[S_GH:S_GH + n_gh] = gh_x
    out[S_GH + n_gh:S_GH + 2 * n_gh] = gh_w / math.sqrt(2.0 * math.pi)
    out[cov_at:cov_at + tables.size] = tables.ravel()
    out[cov_at + tables.size:] = exits
    out.setflags(write=False)
    return out


def _entry(params: Params) -> tuple[Params, np.ndarray, np.ndarray]:
    key = id(params)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is params:
        return hit
    if params.geometry.conflicts.shape[0] > 62:
        raise ValueError("the zone bitmask holds at most 62 conflict points")
    nominal = apply_overrides(params, {"noise_model": "none"}).kernel
    entry = (params, _pack(params), nominal)
    if len(_CACHE) >= _CACHE_SIZE:
        del _CACHE[next(iter(_CACHE))]
    _CACHE[key] = entry
    return entry


def safety_vector(params: Params) -> np.ndarray:
    """The read-only float64 vector the safety kernels index with ``S_*``.

    With ``uncertainty_model="lane_agnostic"`` the covariance tables give both lanes the mean
    of the two lanes' ``v`` and ``phi`` multipliers (as the world's ``"lane_agnostic"`` noise);
    ``"deterministic"`` sets the ``S_DETERMINISTIC`` flag (zero covariance).
    """
    return _entry(params)[1]


def nominal_kernel(params: Params) -> np.ndarray:
    """Kernel vector of ``params`` with ``noise_model="none"``: the nominal ``f_IDM`` world."""
    return _entry(params)[2]
