"""Layout of the numeric parameter vector the numba kernels read.

The ``P_*`` constants index the read-only float64 vector ``[N_KP]`` that
:attr:`roundabout_env.config.Params.kernel` packs (in :data:`KERNEL_NAMES` order), and the
``NOISE_*`` codes are the values of its ``P_NOISE_MODE`` entry. The layout imports nothing
from the configuration, so kernels take their indices from here without importing it.
"""

from __future__ import annotations

KERNEL_NAMES = (
    "dt", "v_max", "a_max", "phi_dot_max", "lk_lateral_time", "lk_heading_time",
    "lk_max_heading", "lk_full_speed", "lc_front_gap", "lc_rear_gap", "length", "width",
    "time_headway", "min_gap", "idm_accel", "idm_decel", "idm_delta", "brake_max",
    "exit_gap_factor", "look_ahead", "noise_mode", "sigma_accel", "sigma_yaw", "mult_v_inner",
    "mult_v_outer", "mult_phi_inner", "mult_phi_outer", "exit_gain", "exit_sigma",
    "lane_width", "start_spacing", "forced_crit_gap", "gap_clear_margin", "yield_decel_max",
    "entry_accel",
)
"""Names of the vector's entries, in index order."""
P_DT, P_VMAX, P_AMAX, P_PHIDOT_MAX, P_LK_TLAT, P_LK_THEAD, P_LK_MAXH, P_LK_FULLV, \
    P_LC_FRONT, P_LC_REAR, P_LEN, P_WID, P_IDM_T, P_IDM_S0, P_IDM_A, P_IDM_B, P_IDM_DELTA, \
    P_BRAKE_MAX, P_EXIT_GAP_FACTOR, P_LOOK_AHEAD, P_NOISE_MODE, P_SIG_A, P_SIG_YAW, \
    P_MULT_V_IN, P_MULT_V_OUT, P_MULT_PHI_IN, P_MULT_PHI_OUT, P_EXIT_GAIN, P_EXIT_SIGMA, \
    P_LANE_W, P_SPAWN_GAP, P_FORCED_GAP, P_GAP_CLEAR_MARGIN, P_YIELD_DECEL, P_ENTRY_ACCEL = \
    range(len(KERNEL_NAMES))
N_KP = len(KERNEL_NAMES)

NOISE_NONE = 0
NOISE_LANE_SPECIFIC = 1
NOISE_LANE_AGNOSTIC = 2
NOISE_CODES = {"none": NOISE_NONE, "lane_specific": NOISE_LANE_SPECIFIC,
               "lane_agnostic": NOISE_LANE_AGNOSTIC}
"""``HdvConfig.noise_model`` -> its ``P_NOISE_MODE`` code."""
