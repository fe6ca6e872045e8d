import math

import numpy as np
import pytest
from conftest import place

from roundabout_env.dynamics import Controls, driver_decisions, route_paths, step
from roundabout_env.episode import run_episode
from roundabout_env.geometry import CF_LEAD_IN, CF_MAJOR_S, ENTRY_LINE, RING, SEG_LEN, seg_id
from roundabout_env.hdv import gap_accepted, idm_accel, lane_keeper, noise_scales
from roundabout_env.kernel_params import P_MULT_PHI_IN, P_MULT_PHI_OUT
from roundabout_env.scenarios import make_params
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_S,
    I_COMMITTED,
    I_STAGE,
    I_STATUS,
    WorldState,
)


def test_idm_hand_values(params):
    kp = params.kernel
    assert idm_accel(0.0, 6.5, 1.5, 1e6, 0.0, 1.5, kp) == pytest.approx(1.5)
    assert idm_accel(6.5, 6.5, 1.5, 1e6, 0.0, 1.5, kp) == pytest.approx(0.0)
    # At the equilibrium gap s* = s0 + v T the interaction term is exactly -a.
    v = 5.0
    assert idm_accel(v, 6.5, 1.5, 2.0 + v * 1.5, v, 1.5, kp) == pytest.approx(-1.5 * (v / 6.5) ** 4)


def test_lane_keeper_steers_back(params):
    kp = params.kernel
    assert lane_keeper(1.0, 0.0, 5.0, kp) < 0.0  # right of centre: turn left
    assert lane_keeper(-1.0, 0.0, 5.0, kp) > 0.0
    assert lane_keeper(0.0, 0.0, 5.0, kp) == 0.0
    assert abs(lane_keeper(3.0, 0.0, 5.0, kp)) <= params.dynamics.phi_dot_max
    assert lane_keeper(1.0, 0.0, 0.0, kp) == 0.0  # a car at rest does not turn


def _entry_scene(params, ring_speed: float | None):
    """HDV 6 m before the right-lane yield line of arm 0; optionally a CAV on the outer ring
    lane 12 m upstream of the merge point."""
    geo = params.geometry
    el = seg_id(ENTRY_LINE, 0, 1)
    st = WorldState.empty(2 if ring_speed is not None else 1)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=1, lane=1,
          s=geo.seg[el, SEG_LEN] - 6.0, speed=4.0, is_cav=False, crit_gap=3.0)
    if ring_speed is not None:
        s_merge = 24.0 * geo.merge_theta[0, 1]
        place(st, 1, params, stage=RING, arm_in=3, arm_out=2, lane=1, s=s_merge - 12.0,
              speed=ring_speed, is_cav=True, agent=0)
    return st


def test_yields_to_a_fast_circulating_cav(params):
    # The CAV is already past the entry's reference line and clears the merge before the
    # HDV gets there: the HDV accepts the gap behind it and must end up behind it.
    st = _entry_scene(params, ring_speed=8.0)
    rng = np.random.default_rng(0)
    c = Controls.idle(st.n)
    for _ in range(60):
        st = step(st, c, params, rng)
        assert st.i[I_STATUS, 0] == ACTIVE
        if st.i[I_STAGE, 0] == RING:
            break
    # It merged behind the CAV, at least a car length plus the jam gap behind it.
    assert st.i[I_STAGE, 0] == RING
    assert st.f[F_S, 1] - st.f[F_S, 0] > params.vehicle.length + params.hdv.min_gap


def test_enters_a_free_ring(params):
    st = _entry_scene(params, ring_speed=None)
    accel, _ = driver_decisions(st, params)
    assert accel[0] > 0.0
    rng = np.random.default_rng(0)
    for _ in range(15):
        st = step(st, Controls.idle(1), params, rng)
    assert st.i[I_STAGE, 0] >= RING - 1 and st.i[I_COMMITTED, 0] == 1


def test_noise_is_lane_specific():
    ls = make_params("case2").kernel
    la = make_params("case2", noise_model="lane_agnostic").kernel
    on_axis = (0.0, 30.0)  # on arm 1's axis; (30, 30) is half-way between arms 0 and 1
    inner, outer = noise_scales(0, 30.0, 30.0, ls), noise_scales(1, 30.0, 30.0, ls)
    assert inner[0] < outer[0] and inner[1] < outer[1]
    assert noise_scales(0, 30.0, 30.0, la) == noise_scales(1, 30.0, 30.0, la)
    assert ls[P_MULT_PHI_IN] == 0.6 and ls[P_MULT_PHI_OUT] == 1.4
    # Exit amplification: larger on an arm axis than half-way between arms.
    assert noise_scales(1, *on_axis, ls)[0] > outer[0]
    assert math.isclose(noise_scales(1, 30.0, 30.0, ls)[0] / 1.3,
                        1.0 + 2 * math.exp(-(math.pi / 4) ** 2 / (2 * 0.25 ** 2)), rel_tol=1e-9)


@pytest.mark.slow
def test_hdv_only_is_safe_and_flows():
    episodes, collided, exited, total = 100, 0, 0, 0
    for seed in range(episodes):
        log = run_episode("hdv_only", seed=seed).log
        final = log.status[-1]
        collided += bool(np.any(log.status == COLLIDED))
        exited += int(np.sum(final == EXITED))
        total += final.size
    assert collided <= 1
    assert exited / total >= 0.99


def _gap_scene(params, crit_gap: float) -> WorldState:
    """HDV at 6 m/s 4 m before arm 0's right-lane yield line; an HDV on the outer ring lane
    whose headway at the entry's reference line is 4 s."""
    geo = params.geometry
    el = seg_id(ENTRY_LINE, 0, 1)
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=1, lane=1,
          s=geo.seg[el, SEG_LEN] - 4.0, speed=6.0, is_cav=False, crit_gap=crit_gap)
    row = 3  # arm 0's right-lane merge (geometry.arc_conflict_rows)
    d_ring = geo.conflicts[row, CF_LEAD_IN] + 4.0 * 6.5
    place(st, 1, params, stage=RING, arm_in=3, arm_out=2, lane=1,
          s=geo.conflicts[row, CF_MAJOR_S] - d_ring, speed=6.5, is_cav=False)
    return st


@pytest.mark.parametrize(("crit_gap", "accepts"), [(3.0, True), (5.0, False)])
def test_critical_headway_decides_the_entry(params, crit_gap, accepts):
    st = _gap_scene(params, crit_gap)
    geo = params.geometry
    _, _, d_major, d_minor = route_paths(st.f, st.i, geo.seg, geo.merge_theta,
                                         geo.diverge_theta, geo.conflicts, geo.ring_radius)
    assert gap_accepted(st.f, st.i, geo.conflicts, params.kernel, d_major, d_minor, 0) == accepts

