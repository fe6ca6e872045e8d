"""The numeric parameter vector the numba kernels read, packed from :class:`Params`."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from roundabout_env.config import Params

_NAMES = (
    "dt", "v_max", "a_max", "phi_dot_max", "lk_lateral_time", "lk_heading_time",
    "lk_max_heading", "lk_full_speed", "lc_front_gap", "lc_rear_gap", "length", "width",
    "time_headway", "min_gap", "idm_accel", "idm_decel", "idm_delta", "brake_max",
    "exit_gap_factor", "look_ahead", "noise_mode", "sigma_accel", "sigma_yaw", "mult_v_inner",
    "mult_v_outer", "mult_phi_inner", "mult_phi_outer", "exit_gain", "exit_sigma",
    "lane_width", "start_spacing",
)
P_DT, P_VMAX, P_AMAX, P_PHIDOT_MAX, P_LK_TLAT, P_LK_THEAD, P_LK_MAXH, P_LK_FULLV, \
    P_LC_FRONT, P_LC_REAR, P_LEN, P_WID, P_IDM_T, P_IDM_S0, P_IDM_A, P_IDM_B, P_IDM_DELTA, \
    P_BRAKE_MAX, P_EXIT_GAP_FACTOR, P_LOOK_AHEAD, P_NOISE_MODE, P_SIG_A, P_SIG_YAW, \
    P_MULT_V_IN, P_MULT_V_OUT, P_MULT_PHI_IN, P_MULT_PHI_OUT, P_EXIT_GAIN, P_EXIT_SIGMA, \
    P_LANE_W, P_SPAWN_GAP = range(len(_NAMES))
N_KP = len(_NAMES)

NOISE_NONE = 0
NOISE_LANE_SPECIFIC = 1
NOISE_LANE_AGNOSTIC = 2
_NOISE_CODE = {"none": NOISE_NONE, "lane_specific": NOISE_LANE_SPECIFIC,
               "lane_agnostic": NOISE_LANE_AGNOSTIC}

# Index of v and phi in the paper's state order (r, theta, v, phi, l).
_V, _PHI = 2, 3


@lru_cache(maxsize=64)
def kernel_params(params: Params) -> np.ndarray:
    """Pack ``params`` into the read-only float64 vector ``[N_KP]`` the kernels index.

    The noise multipliers come from ``M_lane``: acceleration noise uses its ``v`` entry and
    heading-rate noise its ``phi`` entry. Lane-agnostic noise gives both lanes the mean of the
    two lanes' entries.
    """
    d, h, veh = params.dynamics, params.hdv, params.vehicle
    m_in, m_out = h.lane_mult_inner, h.lane_mult_outer
    mult = [m_in[_V], m_out[_V], m_in[_PHI], m_out[_PHI]]
    if h.noise_model == "lane_agnostic":
        mv = 0.5 * (m_in[_V] + m_out[_V])
        mp = 0.5 * (m_in[_PHI] + m_out[_PHI])
        mult = [mv, mv, mp, mp]
    values = {
        "dt": d.dt, "v_max": d.v_max, "a_max": d.a_max, "phi_dot_max": d.phi_dot_max,
        "lk_lateral_time": d.lk_lateral_time, "lk_heading_time": d.lk_heading_time,
        "lk_max_heading": d.lk_max_heading, "lk_full_speed": d.lk_full_speed,
        "lc_front_gap": d.lc_front_gap, "lc_rear_gap": d.lc_rear_gap, "length": veh.length,
        "width": veh.width, "time_headway": h.time_headway, "min_gap": h.min_gap,
        "idm_accel": h.accel, "idm_decel": h.decel, "idm_delta": h.delta,
        "brake_max": h.brake_max, "exit_gap_factor": h.exit_gap_factor,
        "look_ahead": h.look_ahead, "noise_mode": _NOISE_CODE[h.noise_model],
        "sigma_accel": h.sigma_accel, "sigma_yaw": h.sigma_yaw, "mult_v_inner": mult[0],
        "mult_v_outer": mult[1], "mult_phi_inner": mult[2], "mult_phi_outer": mult[3],
        "exit_gain": h.exit_gain, "exit_sigma": h.exit_sigma,
        "lane_width": params.road.lane_width, "start_spacing": params.scenario.start_spacing,
    }
    out = np.array([float(values[name]) for name in _NAMES])
    out.setflags(write=False)
    return out
