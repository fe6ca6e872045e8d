import math

import numpy as np
import pytest
from conftest import place

from roundabout_env.dynamics import Controls, driver_decisions, route_paths, step, update_pose
from roundabout_env.episode import run_episode
from roundabout_env.geometry import (
    CF_LEAD_IN,
    CF_MAJOR_S,
    ENTRY_LINE,
    EXIT_ARC,
    RING,
    SEG_LEN,
    seg_id,
)
from roundabout_env.hdv import (
    gap_accepted,
    idm_accel,
    lane_keeper,
    max_reach_beyond_half_width,
    noise_scales,
    reach_beyond_half_width,
)
from roundabout_env.kernel_params import P_MULT_PHI_IN, P_MULT_PHI_OUT
from roundabout_env.scenarios import make_params
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_PHI,
    F_S,
    F_X,
    F_Y,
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



def test_reach_beyond_half_width_hand_values(params):
    kp = params.kernel
    assert reach_beyond_half_width(0.0, kp) == 0.0
    # At 90 degrees the car lies across its lane: half its length, less half its width.
    assert reach_beyond_half_width(math.pi / 2, kp) == pytest.approx(0.5 * (4.5 - 1.8))
    phi = 0.25
    assert reach_beyond_half_width(-phi, kp) == pytest.approx(
        0.5 * (1.8 * math.cos(phi) + 4.5 * math.sin(phi)) - 0.9)


def test_max_reach_beyond_half_width_bounds_every_heading(params):
    kp = params.kernel
    bound = max_reach_beyond_half_width(kp)
    assert bound == pytest.approx(0.5 * (math.hypot(1.8, 4.5) - 1.8))  # 1.52 m
    reach = [reach_beyond_half_width(phi, kp) for phi in np.linspace(-math.pi, math.pi, 20001)]
    assert max(reach) <= bound
    assert reach_beyond_half_width(math.atan2(4.5, 1.8), kp) == pytest.approx(bound)  # attained


@pytest.mark.parametrize(("phi", "is_leader"), [(0.0, False), (-0.25, True)])
def test_an_angled_car_of_the_other_lane_is_a_leader_by_its_corners(params, phi, is_leader):
    # An HDV on the outer ring lane (r = 24 m) at 5 m/s; 9 m ahead a CAV stands on the inner
    # lane (r = 20 m) with its centre 1.7 m outward of it (r = 21.7 m), 2.3 m from the HDV's
    # lane centre: beyond the 2.1 m (width + 0.3 m) at which an aligned car's side reaches
    # into the HDV's footprint. Turned 0.25 rad inward, as in a lane change, its outer rear
    # corner reaches 0.5 (1.8 cos 0.25 + 4.5 sin 0.25) = 1.43 m from its centre across the
    # lane, to r = 23.1 m, inside it: the HDV must brake for it, not drive on.
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=24.0 * 1.0, speed=5.0,
          is_cav=False)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0 * (1.0 + 9.0 / 24),
          e=1.7, speed=0.0, is_cav=True, agent=0)
    st.f[F_PHI, 1] = phi
    update_pose(st.f, st.i, params.geometry.seg, 1)
    accel, _ = driver_decisions(st, params)
    if is_leader:
        # IDM behind a standing car 9 - 4.5 = 4.5 m ahead, clipped at brake_max.
        assert accel[0] == pytest.approx(-params.hdv.brake_max)
    else:
        assert accel[0] == pytest.approx(idm_accel(5.0, 6.5, 1.5, 1e9, 0.0, 1.5, params.kernel))


def _braking_for_standing(params, gap: float, speed: float) -> float:
    """IDM acceleration behind a standing car ``gap`` [m] ahead, clipped at brake_max."""
    return max(-params.hdv.brake_max,
               idm_accel(speed, 6.5, 1.5, gap, 0.0, params.hdv.accel, params.kernel))


@pytest.mark.parametrize(("past", "is_leader"), [(6.6, True), (11.5, False)])
def test_a_car_about_to_leave_the_ring_sees_a_ring_car_just_past_its_exit(params, past,
                                                                         is_leader):
    # An HDV on the outer lane 0.1 m before its diverge point at 4 m/s; a car stands on the
    # outer lane ``past`` m (centre) beyond that point. 6.6 m past it, its rear is 4.35 m
    # into the stretch where the exit arc still overlaps the lane (a collision of the
    # all-arms capacity runs before 2026-12-24 was this, with a 6.5 m cut-off by centre):
    # a leader 0.1 + 6.6 - 4.5 = 2.2 m ahead. Beyond 6.5 m + a length it is not.
    geo = params.geometry
    exit_s = geo.diverge_theta[1, 1] * 24.0
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=1, lane=1, s=exit_s - 0.1, speed=4.0,
          is_cav=False)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=3, lane=1, s=exit_s + past, speed=0.0,
          is_cav=False)
    accel, _ = driver_decisions(st, params)
    if is_leader:
        assert accel[0] == pytest.approx(_braking_for_standing(params, 0.1 + past - 4.5, 4.0))
    else:
        assert accel[0] > 0.0


@pytest.mark.parametrize(("arc_s", "is_leader"), [(6.6, True), (14.0, False)])
def test_a_car_on_an_inner_exit_arc_is_a_leader_while_its_body_is_in_the_lane(params, arc_s,
                                                                            is_leader):
    # A car stands on the exit arc of arm 2 from the inner lane, 6.6 m along it, where the
    # arc crosses the outer lane at about 0.7 rad to the ring: its centre is 2.3 m outward
    # of the inner lane, its inner rear corner still in it. The HDV behind on the inner
    # lane (2 m/s) must treat it as a leader at the arc length abreast of it (the other
    # collision of those runs: it drove into that corner once the car was 6.5 m along).
    # 14 m along, its body is clear of the lane.
    st = WorldState.empty(2)
    place(st, 1, params, stage=EXIT_ARC, arm_in=0, arm_out=2, lane=0, s=arc_s, speed=0.0,
          is_cav=False)
    abreast = math.atan2(st.f[F_Y, 1], st.f[F_X, 1]) % (2 * math.pi) * 20.0
    place(st, 0, params, stage=RING, arm_in=0, arm_out=3, lane=0, s=abreast - 8.0, speed=2.0,
          is_cav=False)
    accel, _ = driver_decisions(st, params)
    if is_leader:
        r = math.hypot(st.f[F_X, 1], st.f[F_Y, 1])
        assert 21.9 < r < 23.0  # beyond where an aligned car would count
        assert accel[0] == pytest.approx(_braking_for_standing(params, 8.0 - 4.5, 2.0))
    else:
        assert accel[0] > 0.0
