import hashlib
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import place

from roundabout_env.dynamics import (
    Controls,
    spawn_waiting,
    step,
    step_buffers,
    step_kernel_into,
)
from roundabout_env.geometry import (
    ENTRY_ARC,
    ENTRY_LINE,
    EXIT_LINE,
    RING,
    SEG_LEN,
    seg_id,
)
from roundabout_env.scenarios import initial_state, make_params
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_E,
    F_EXIT_TIME,
    F_PHI,
    F_S,
    F_SPAWN_TIME,
    F_V,
    F_X,
    F_Y,
    I_COMMITTED,
    I_LANE,
    I_LC_RESULT,
    I_PARTNER,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    OFFROAD,
    WAITING,
    WorldState,
)

DT = 0.2


def _controls(n, accel=0.0, yaw=0.0, lc=0, keep=False):
    c = Controls.idle(n)
    c.accel[:] = accel
    c.yaw_rate[:] = yaw
    c.lane_change[:] = lc
    c.lane_keep[:] = keep
    return c


def _one(params, **kw):
    st = WorldState.empty(1)
    place(st, 0, params, is_cav=True, agent=0, **kw)
    return st


def test_ring_kinematics_match_the_paper(params):
    st = _one(params, stage=RING, arm_in=0, arm_out=2, lane=1, s=24.0 * 1.0, speed=5.0)
    out = step(st, _controls(1), params, np.random.default_rng(0))
    assert math.isclose(out.f[F_S, 0] / 24.0, 1.0 + 5.0 * DT / 24.0)
    r, theta = out.polar()
    assert math.isclose(r[0], 24.0) and math.isclose(theta[0], 1.0 + 5.0 * DT / 24.0)
    # With a heading and an offset: dr = v sin(phi) dt (radial erratum fixed),
    # dtheta = v cos(phi) / r dt.
    st.f[F_PHI, 0] = 0.1
    st.f[F_E, 0] = 1.0
    out = step(st, _controls(1), params, np.random.default_rng(0))
    r, theta = out.polar()
    assert math.isclose(r[0], 25.0 + 5.0 * math.sin(0.1) * DT, rel_tol=1e-12)
    assert math.isclose(out.f[F_S, 0] / 24.0, 1.0 + 5.0 * math.cos(0.1) / 25.0 * DT,
                        rel_tol=1e-12)
    assert math.isclose(out.f[F_PHI, 0], 0.1)


def test_control_inputs_and_saturation(params):
    st = _one(params, stage=RING, arm_in=0, arm_out=2, lane=1, s=30.0, speed=9.8)
    out = step(st, _controls(1, accel=3.0, yaw=0.5), params, np.random.default_rng(0))
    assert out.f[F_V, 0] == 10.0  # sat at v_max
    assert math.isclose(out.f[F_PHI, 0], 0.5 * DT)
    st.f[F_V, 0] = 0.2
    out = step(st, _controls(1, accel=-3.0), params, np.random.default_rng(0))
    assert out.f[F_V, 0] == 0.0


def test_step_is_pure(params):
    st = initial_state(params, np.random.default_rng(3))
    before = st.copy()
    step(st, _controls(st.n, accel=1.0, keep=True), params, np.random.default_rng(0))
    assert st == before


def test_lane_change_granted_moves_lane_not_vehicle(params):
    st = _one(params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0 * 1.0, speed=5.0)
    out = step(st, _controls(1, lc=1, keep=True), params, np.random.default_rng(0))
    assert out.i[I_LC_RESULT, 0] == 1 and out.i[I_LANE, 0] == 1
    # e jumped by -4 m at the start of the step: the centre is still near r = 20.
    r, _ = out.polar()
    assert math.isclose(r[0], 20.0, abs_tol=1e-9)
    assert math.isclose(out.f[F_E, 0], -4.0, abs_tol=1e-9)
    # The lane keeper then steers outward: relative heading turns right (positive).
    out2 = step(out, _controls(1, keep=True), params, np.random.default_rng(0))
    assert out2.f[F_PHI, 0] > 0.0


def test_lane_change_refused_by_gap_condition(params):
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0 * 1.0, speed=5.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=24.0 * (1.0 + 5.0 / 24),
          speed=5.0, is_cav=True, agent=1)  # 5 m ahead in the target lane
    out = step(st, _controls(2, lc=np.array([1, 0]), keep=True), params,
               np.random.default_rng(0))
    assert out.i[I_LC_RESULT, 0] == -1 and out.i[I_LANE, 0] == 0
    # Off the ring there is no target lane: refused too.
    st1 = _one(params, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=0, s=10.0, speed=5.0)
    assert step(st1, _controls(1, lc=1), params, np.random.default_rng(0)).i[I_LC_RESULT, 0] == -1
    st1 = _one(params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0, speed=5.0)
    assert step(st1, _controls(1, lc=-1), params, np.random.default_rng(0)).i[I_LC_RESULT, 0] == -1


def test_an_hdv_past_its_planned_lanes_exit_plans_to_leave_from_its_own_lane(params):
    geo = params.geometry
    inner, outer = geo.diverge_theta[2, 0], geo.diverge_theta[2, 1]
    assert outer < inner  # the outer lane's exit arc leaves first
    r0 = geo.ring_radius[0]

    def plan_after_one_step(theta):
        st = WorldState.empty(1)
        place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=theta * r0, speed=6.0,
              is_cav=False)
        st.i[I_PLAN_LANE, 0] = 1  # bound for the outer lane's exit
        return step(st, Controls.idle(1), params, np.random.default_rng(0)).i[I_PLAN_LANE, 0]

    assert plan_after_one_step(outer - 0.3) == 1  # still ahead of the outer diverge point
    assert plan_after_one_step(0.5 * (inner + outer)) == 0  # too late: leaves from lane 0


def test_collision_removes_and_flags_both(params):
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=30.0, speed=8.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=35.0, speed=0.0,
          is_cav=True, agent=1)
    out = step(st, _controls(2), params, np.random.default_rng(0))
    assert list(out.i[I_STATUS]) == [COLLIDED, COLLIDED]
    assert list(out.i[I_PARTNER]) == [1, 0]
    assert np.allclose(out.f[F_EXIT_TIME], DT)


def test_offroad_into_the_island(params):
    st = _one(params, stage=RING, arm_in=0, arm_out=2, lane=0, s=10.0, speed=8.0, e=-0.9)
    st.f[F_PHI, 0] = -0.6  # pointing left, i.e. inward
    out = step(st, _controls(1), params, np.random.default_rng(0))
    assert out.i[I_STATUS, 0] == OFFROAD


def test_segment_transitions_and_exit(params):
    geo = params.geometry
    el = seg_id(ENTRY_LINE, 1, 0)
    st = _one(params, stage=ENTRY_LINE, arm_in=1, arm_out=3, lane=0,
              s=geo.seg[el, SEG_LEN] - 0.5, speed=5.0)
    out = step(st, _controls(1), params, np.random.default_rng(0))
    assert out.i[I_STAGE, 0] == ENTRY_ARC and out.i[I_COMMITTED, 0] == 1
    assert math.isclose(out.f[F_S, 0], 0.5)
    xl = seg_id(EXIT_LINE, 3, 0)
    st = _one(params, stage=EXIT_LINE, arm_in=1, arm_out=3, lane=0,
              s=geo.seg[xl, SEG_LEN] - 0.5, speed=5.0)
    out = step(st, _controls(1), params, np.random.default_rng(0))
    assert out.i[I_STATUS, 0] == EXITED and out.f[F_EXIT_TIME, 0] == pytest.approx(DT)


def _trajectory_digest(scenario: str, seed: int, n_steps: int) -> str:
    params = make_params(scenario)
    rng = np.random.default_rng(seed)
    st = initial_state(params, rng)
    c = _controls(st.n, accel=0.5, keep=True)
    h = hashlib.sha256()
    for _ in range(n_steps):
        st = step(st, c, params, rng)
        h.update(st.f.tobytes())
        h.update(st.i.tobytes())
    return h.hexdigest()


def test_same_seed_bit_identical_also_across_processes():
    here = _trajectory_digest("case2", 7, 150)
    assert here == _trajectory_digest("case2", 7, 150)
    assert here != _trajectory_digest("case2", 8, 150)
    code = ("import sys; sys.path.insert(0, 'tests'); from test_dynamics import "
            "_trajectory_digest as d; print(d('case2', 7, 150))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert other == here


def test_noise_none_draws_nothing(params):
    st = initial_state(params, np.random.default_rng(0))
    rng = np.random.default_rng(5)
    state_before = rng.bit_generator.state
    step(st, _controls(st.n, keep=True), params, rng)
    assert rng.bit_generator.state == state_before
    noisy = make_params("case2")
    step(st, _controls(st.n, keep=True), noisy, rng)
    assert rng.bit_generator.state != state_before
    assert F_X < F_Y


def test_reused_step_buffers_give_the_same_steps():
    """``step_kernel_into`` with one set of dirty work arrays reused over a noisy Case 2 run
    (HDV lane changes, gap acceptance, exits) matches ``step`` bit for bit at every step."""
    params = make_params("case2")
    geo = params.geometry.kernel_arrays
    rng = np.random.default_rng(11)
    st = initial_state(params, rng)
    buffers = step_buffers(st.n, params.geometry.conflicts.shape[0])
    for b in buffers:
        b[...] = 7  # stale contents must not matter
    f, i = st.f.copy(), st.i.copy()
    changes = 0
    for k in range(120):
        c = Controls(np.full(st.n, 0.5), np.zeros(st.n), np.array([(k % 3) - 1] * st.n),
                     np.ones(st.n, dtype=np.bool_))
        noise = np.random.default_rng(k).standard_normal((2, st.n))
        nxt = step(st, c, params, np.random.default_rng(k))
        step_kernel_into(f, i, st.t, *geo, params.kernel, c.accel, c.yaw_rate,
                         c.lane_change, c.lane_keep, noise, buffers)
        assert np.array_equal(f, nxt.f) and np.array_equal(i, nxt.i), k
        changes += int(np.sum(nxt.i[I_LC_RESULT] != 0))
        st = nxt
    assert changes > 0
    assert np.any(st.i[I_STATUS] == EXITED)


@pytest.mark.parametrize(("lead_s", "lead_speed", "expected"), [
    (40.0, 0.0, 6.0),  # far ahead: it arrives at its drawn speed
    (12.0, 0.0, math.sqrt(2 * 2.0 * (12.0 - 4.5 - 2.0))),  # stops 2 m behind at 2 m/s^2
    (12.0, 3.0, math.sqrt(3.0 ** 2 + 2 * 2.0 * (12.0 - 4.5 - 2.0))),
    (9.0, 0.0, None),  # within start_spacing: it waits
])
def test_an_arrival_behind_a_queue_comes_no_faster_than_it_can_stop(params, lead_s, lead_speed,
                                                                    expected):
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=lead_s,
          speed=lead_speed, is_cav=False)
    place(st, 1, params, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=0.0, speed=6.0,
          is_cav=True, agent=0)
    st.i[I_STATUS, 1] = WAITING
    st.f[F_SPAWN_TIME, 1] = 1.0
    spawn_waiting(st.f, st.i, params.geometry.seg, params.kernel, 1.0)
    if expected is None:
        assert st.i[I_STATUS, 1] == WAITING
    else:
        assert st.i[I_STATUS, 1] == ACTIVE
        assert st.f[F_V, 1] == pytest.approx(expected)
