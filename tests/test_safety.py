import math

import numpy as np
import pytest
from conftest import place, place_oncoming_pair
from hypothesis import given
from hypothesis import strategies as st

import roundabout_env
from roundabout_env.config import apply_overrides
from roundabout_env.dynamics import Controls, step
from roundabout_env.geometry import CF_X, CF_Y, ENTRY_ARC, ENTRY_LINE, EXIT_ARC, EXIT_LINE, RING
from roundabout_env.hdv import exit_proximity
from roundabout_env.safety import (
    FAIL_C2B,
    FAIL_CC,
    FAIL_CH,
    KIND_C2C,
    KIND_C2H,
    assess,
    c2b_distance,
    c2b_penalty,
    collision_probability,
    hdv_covariance,
    instantaneous_risk,
    pair_distance,
    predict_nominal,
    q_cc,
    q_ch,
    reachable_set,
    safe_distance,
    temporal_risk,
    zone_count,
)
from roundabout_env.safety.params import S_PAR_D_SAFE, safety_vector
from roundabout_env.safety.risk import SIDE_NONE, SIDE_OPPOSITE, SIDE_PARALLEL, side_by_side
from roundabout_env.scenarios import initial_state, make_params
from roundabout_env.state import (
    EXITED,
    F_PHI,
    F_PSI,
    F_V,
    F_X,
    F_Y,
    I_LANE,
    I_STATUS,
    WorldState,
)

P = make_params("case2")
L, W = 4.5, 1.8
R_IN, R_OUT = 20.0, 24.0
FREE = math.pi / 3  # a ring angle more than zone_radius from every conflict point
A = np.array


def ring_pose(theta, radius):
    """Centre and heading of a car centred on a ring lane, driving counter-clockwise."""
    return radius * math.cos(theta), radius * math.sin(theta), theta + math.pi / 2


# -- distance, safe distance, zones ---------------------------------------------------------


def test_pair_distance_overlap_side_by_side_and_far():
    d = pair_distance(A([0.0, 0.0, 0.0]), A([0.0, 0.0, 0.0]), A([0.0, 0.0, 0.0]),
                      A([1.0, 0.0, 100.0]), A([0.5, 3.0, 0.0]), A([0.3, 0.0, 0.0]), P)
    assert d[0] == 0.0
    assert d[1] == pytest.approx(3.0 - W)
    assert d[2] == pytest.approx(100.0 - L)


def dsafe(v_i=5.0, v_j=5.0, psi_i=0.0, psi_j=0.0, l_i=0, l_j=0, nz=0, params=P):
    return safe_distance(A([v_i]), A([v_j]), A([psi_i]), A([psi_j]), A([l_i]), A([l_j]),
                         A([nz]), params)[0]


def test_safe_distance_hand_values():
    assert dsafe() == pytest.approx(2.0)  # equal speeds, same heading and lane: d_min
    # |dv| = 6: base max(2, 0.5 * 6) = 3, alpha_v = 1 + 0.5 * 6 / 6 = 1.5.
    assert dsafe(8.0, 2.0) == pytest.approx(4.5)
    assert dsafe(2.0, 8.0) == pytest.approx(4.5)  # swapped speeds
    assert dsafe(3.0, -3.0) == pytest.approx(4.5)  # opposite velocities: |dv| = 6
    # |dv| = 2: base d_min, alpha_v = 1 + 0.5 * 2 / 6.
    assert dsafe(6.0, 4.0) == pytest.approx(2.0 * (1 + 1 / 6))
    assert dsafe(psi_i=0.5 * math.pi) == pytest.approx(2.0 * 1.25)  # alpha_phi
    assert dsafe(psi_i=math.pi - 0.1, psi_j=-math.pi + 0.1) == pytest.approx(
        2.0 * (1 + 0.5 * 0.2 / math.pi))  # wrapped heading difference
    assert dsafe(l_i=0, l_j=1) == pytest.approx(2.0 * 1.3)  # alpha_l, both lanes
    assert dsafe(l_i=1, l_j=0) == pytest.approx(2.0 * 1.3)
    assert dsafe(l_i=1, l_j=1) == pytest.approx(2.0)
    assert dsafe(nz=1) == pytest.approx(4.0)  # alpha_z
    assert dsafe(nz=2) == pytest.approx(6.0)
    assert dsafe(8.0, 2.0, 0.0, math.pi, 0, 1, 1) == pytest.approx(3 * 1.5 * 1.5 * 1.3 * 2)


def test_zone_count_in_and_out_of_a_conflict_zone():
    cf = P.geometry.conflicts
    x0, y0 = cf[0, CF_X], cf[0, CF_Y]  # arm 0: left entry lane crossing the outer ring lane
    th0 = math.atan2(y0, x0)
    x1, y1, _ = ring_pose(th0 + 1.0 / R_OUT, R_OUT)  # 1 m on, still within 5 m of it only
    xf, yf, _ = ring_pose(FREE, R_OUT)
    xg, yg, _ = ring_pose(FREE + 0.3, R_IN)
    n = zone_count(A([x0, xf, 60.0, x0]), A([y0, yf, 2.0, y0]), A([x1, xg, 70.0, xf]),
                   A([y1, yg, 2.0, yf]), P)
    # Conflict zone + ring annulus; annulus only; an entry arm: none; different zones: annulus.
    assert n.tolist() == [2, 1, 0, 1]


# -- instantaneous and temporal risk --------------------------------------------------------


def test_instantaneous_risk_hand_values():
    ds = 4.0
    r = instantaneous_risk(A([0.0, ds, ds, 10 * ds, 2.0]), A([ds] * 5), A([5.0, 5.0, 8.0, 5.0,
                                                                         3.0]),
                           A([5.0, 5.0, 2.0, 5.0, -3.0]), P)
    assert r[0] == pytest.approx(math.e)  # overlapping pair, equal speeds
    assert r[1] == pytest.approx(1.0)  # exactly at d_safe
    assert r[2] == pytest.approx(1.0 + 6.0 / 10.0)  # at d_safe: 1 + |dv| / v_max
    assert r[3] == pytest.approx(math.exp(-9.0))  # far pair
    assert r[4] == pytest.approx(math.exp(0.5) * 1.6)  # opposite speeds, |dv| = 6


def test_temporal_risk_hand_values():
    ds = 4.0
    d_pred = A([[0.0, 10.0, ds, 0.0],
                [2.0, 20.0, ds, math.nan]])
    rt = temporal_risk(d_pred, A([ds] * 4))
    # T = 2: (rho_1 / 2 + rho_2 / 3) / 2 with rho = max(0, 1 - d / d_safe)^2.
    assert rt[0] == pytest.approx((1.0 / 2 + 0.25 / 3) / 2)
    assert rt[1] == 0.0  # far
    assert rt[2] == 0.0  # exactly at d_safe
    assert rt[3] == pytest.approx(0.25)  # a vehicle that left the map adds nothing
    assert temporal_risk(np.zeros((8, 1)), A([ds]))[0] == pytest.approx(
        sum(1 / (1 + t) for t in range(1, 9)) / 8)  # the maximum, 0.2286
    with pytest.raises(ValueError, match="T, P"):
        temporal_risk(np.zeros(3), A([ds]))


def test_q_cc_and_q_ch_hand_values():
    assert q_cc(A([1.0]), A([0.1]), P)[0] == pytest.approx(0.8 + 3.5 * 0.1)
    assert q_ch(A([1.0]), A([0.1]), A([0.5]), P)[0] == pytest.approx(0.6 + 2.6 * 0.1
                                                                      + 0.6 * 0.5)


# -- C2B ------------------------------------------------------------------------------------


def test_c2b_distance_hand_values():
    xi, yi, pi = ring_pose(FREE, R_IN)
    xo, yo, po = ring_pose(FREE, R_OUT)
    xe, ye, pe = ring_pose(FREE, R_OUT + 0.9)  # off centre towards the outer edge
    xx, yx, px = ring_pose(FREE, R_OUT + 1.8)  # partly off the road
    d = c2b_distance(A([xi, xo, xe, xx]), A([yi, yo, ye, yx]), A([pi, po, pe, px]), P)
    assert d[0] == pytest.approx(R_IN - W / 2 - 18.0)  # inner long side to the island
    assert d[1] == pytest.approx(26.0 - math.hypot(R_OUT + W / 2, L / 2))  # outer corners
    assert d[2] == pytest.approx(26.0 - math.hypot(R_OUT + 0.9 + W / 2, L / 2))
    assert d[3] == 0.0


def test_c2b_penalty_on_both_sides_of_each_breakpoint():
    lo, hi = P.safety.c2b_min, P.safety.c2b_safe  # 0.3 m, 0.9 m
    phi = c2b_penalty(A([0.0, lo - 1e-9, lo, lo + 1e-9, 0.6, hi, hi + 1e-9, 5.0]), P)
    assert phi[0] == phi[1] == phi[2] == -math.inf
    assert phi[3] == pytest.approx(-1.0)
    assert phi[4] == pytest.approx(-(0.3 / 0.6) ** 2)
    assert phi[5] == pytest.approx(-(0.3 / 0.9) ** 2)
    assert phi[6] == 0.0
    assert phi[7] == 0.0


# -- HDV covariance and reachable set -------------------------------------------------------

P_NO_EXIT = make_params("case2", exit_gain=0.0)
MODEL_PARAMS = {m: make_params("case2", uncertainty_model=m)
                for m in ("lane_specific", "lane_agnostic", "deterministic")}
M_IN = np.array(P.hdv.lane_mult_inner)
M_OUT = np.array(P.hdv.lane_mult_outer)
V_, PHI_ = 2, 3  # the v and phi entries of M_lane scale the world's noise


def test_covariance_hand_values():
    # The world's step linearised (safety.prediction): noise enters v and phi, then s and e.
    h, dt = P.hdv, P.dynamics.dt
    v0, c = h.v0_mean, h.delta * h.accel / h.v0_mean  # IDM speed feedback at v0 [1/s]
    for lane, radius, m in ((0, R_IN, M_IN), (1, R_OUT, M_OUT)):
        q_v = (dt * h.sigma_accel * m[V_]) ** 2
        q_phi = (dt * h.sigma_yaw * m[PHI_]) ** 2
        one = hdv_covariance(dt, lane, FREE, P_NO_EXIT)
        assert one[0, 0] == one[1, 1] == 0.0  # positions move from the next step on
        assert one[2, 2] == pytest.approx(q_v)
        assert one[3, 3] == pytest.approx(q_phi)
        two = hdv_covariance(2 * dt, lane, FREE, P_NO_EXIT)
        assert two[0, 0] == pytest.approx((dt * v0) ** 2 * q_phi)  # e' = e + dt v phi
        assert radius ** 2 * two[1, 1] == pytest.approx(dt ** 2 * q_v)  # s' = s + dt v
        assert two[2, 2] == pytest.approx(((1 - dt * c) ** 2 + 1) * q_v)
        assert two[3, 3] == pytest.approx(((1 - dt / P.dynamics.lk_heading_time) ** 2 + 1)
                                          * q_phi)
        assert radius * two[1, 2] == pytest.approx(dt * (1 - dt * c) * q_v)
        assert two[0, 2] == two[2, 3] == two[4, 4] == 0.0
        # Half way between two steps: linear in t.
        mid = hdv_covariance(1.5 * dt, lane, FREE, P_NO_EXIT)
        assert np.allclose(mid, 0.5 * (one + two), rtol=1e-12, atol=0.0)
    # M_exit scales the noise standard deviations where each step's noise entered, on the
    # nominal path back from theta at v0 (back = v0 dt / R per step); at an exit it is 2.
    back = v0 * dt / R_OUT
    theta = 2 * back  # the noise of 2 steps before t = 2 dt entered at the exit at 0 rad
    at_exit = hdv_covariance(2 * dt, 1, theta, P)
    free = hdv_covariance(2 * dt, 1, theta, P_NO_EXIT)
    f1 = (1.0 + exit_proximity(back, P.hdv.exit_sigma)) ** 2  # where the last step's entered
    assert at_exit[0, 0] / free[0, 0] == pytest.approx(4.0, rel=1e-6)  # e: 2 steps back
    assert at_exit[1, 1] / free[1, 1] == pytest.approx(4.0, rel=1e-6)  # s: 2 steps back
    q_v = (dt * h.sigma_accel * M_OUT[V_]) ** 2
    assert at_exit[2, 2] == pytest.approx((4.0 * (1 - dt * c) ** 2 + f1) * q_v, rel=1e-4)


def test_covariance_beyond_the_table_propagates():
    # Tabulated to 12 s by default, to 14 s with horizon = 70 steps: the same values.
    long = make_params("case2", horizon=70)
    for t in (11.9, 12.0, 12.1, 13.0, 13.9):
        for lane in (0, 1):
            assert np.allclose(hdv_covariance(t, lane, 0.7, P),
                               hdv_covariance(t, lane, 0.7, long), rtol=1e-12, atol=0.0)


@given(st.floats(0.0, 30.0), st.floats(-2 * math.pi, 2 * math.pi), st.sampled_from([0, 1]),
       st.sampled_from(["lane_specific", "lane_agnostic", "deterministic"]))
def test_covariance_symmetric_psd(t, theta, lane, model):
    c = hdv_covariance(t, lane, theta, MODEL_PARAMS[model])
    assert c.shape == (5, 5)
    assert np.array_equal(c, c.T)
    assert np.linalg.eigvalsh(c).min() >= -1e-12 * max(1.0, np.abs(c).max())


@given(st.floats(0.21, 12.0), st.floats(-2 * math.pi, 2 * math.pi))
def test_inner_lane_uncertainty_below_outer(t, theta):
    c_in = hdv_covariance(t, 0, theta, P)
    c_out = hdv_covariance(t, 1, theta, P)
    for d in range(4):
        assert c_in[d, d] < c_out[d, d]
    # Without the exit factor the noise-driven entries scale with the multipliers squared.
    c_in = hdv_covariance(t, 0, theta, P_NO_EXIT)
    c_out = hdv_covariance(t, 1, theta, P_NO_EXIT)
    for d, m in ((0, PHI_), (2, V_), (3, PHI_)):
        assert c_out[d, d] / c_in[d, d] == pytest.approx((M_OUT[m] / M_IN[m]) ** 2)


def test_uncertainty_models():
    t, th = 3.0, 0.4
    agn = make_params("case2", uncertainty_model="lane_agnostic", exit_gain=0.0)
    c_agn = [hdv_covariance(t, lane, th, agn) for lane in (0, 1)]
    mean = 0.5 * (M_IN + M_OUT)
    for d, m in ((0, PHI_), (2, V_), (3, PHI_)):  # the R-free entries: both lanes alike
        assert c_agn[0][d, d] == pytest.approx(c_agn[1][d, d])
        assert c_agn[0][d, d] == pytest.approx(
            hdv_covariance(t, 0, th, P_NO_EXIT)[d, d] * (mean[m] / M_IN[m]) ** 2)
    assert not hdv_covariance(t, 1, th, MODEL_PARAMS["deterministic"]).any()
    with pytest.raises(ValueError, match="t must be"):
        hdv_covariance(-1.0, 0, th, P)


def test_uncertainty_growth_ratio_at_12_s():
    c_in, c_out = hdv_covariance(12.0, 0, 0.5, P_NO_EXIT), hdv_covariance(12.0, 1, 0.5,
                                                                           P_NO_EXIT)
    # Radial: heading-rate noise only, so the ratio of the phi multipliers, 1.4 / 0.6.
    assert math.sqrt(c_out[0, 0] / c_in[0, 0]) == pytest.approx(7.0 / 3.0)
    # Along the lane both noises count, each scaled by its multiplier; theta = s / R_l.
    ratio = math.sqrt(c_out[1, 1] / c_in[1, 1]) * R_OUT / R_IN
    assert M_OUT[PHI_] / M_IN[PHI_] < ratio < M_OUT[V_] / M_IN[V_]


def test_reachable_set_bounds():
    radius, v_bound = reachable_set(1.6, P)
    assert radius == pytest.approx((10.0 + 0.2) * 1.6)
    assert v_bound == pytest.approx(10.4)


# -- collision probability ------------------------------------------------------------------


def _np_rect_distance(ca, cb):
    """Exact distance between rectangle ``ca [4, 2]`` and each of ``cb [N, 4, 2]``."""

    def separated(p, q):
        out = np.zeros(q.shape[0], dtype=bool)
        for k in range(2):
            edge = p[:, k + 1] - p[:, k]
            axis = np.stack([-edge[:, 1], edge[:, 0]], axis=-1)[:, None, :]
            pp = (p * axis).sum(-1)
            qq = (q * axis).sum(-1)
            out |= (pp.max(1) < qq.min(1)) | (qq.max(1) < pp.min(1))
        return out

    def point_edges(pts, poly):
        a = poly[:, None, :, :]
        b = np.roll(poly, -1, axis=1)[:, None, :, :]
        p = pts[:, :, None, :]
        v = b - a
        t = np.clip(((p - a) * v).sum(-1) / (v * v).sum(-1), 0.0, 1.0)
        return np.linalg.norm(p - (a + t[..., None] * v), axis=-1).min(axis=(1, 2))

    pa = np.broadcast_to(ca, cb.shape)
    overlap = ~(separated(pa, cb) | separated(cb, pa))
    d = np.minimum(point_edges(pa, cb), point_edges(cb, pa))
    return np.where(overlap, 0.0, d)


def _corners(x, y, psi):
    c, s = math.cos(psi), math.sin(psi)
    loc = A([[L / 2, W / 2], [-L / 2, W / 2], [-L / 2, -W / 2], [L / 2, -W / 2]])
    return np.stack([x + loc[:, 0] * c - loc[:, 1] * s, y + loc[:, 0] * s + loc[:, 1] * c], -1)


def _grid_probability(cav, hdv, v_h, lane, d_safe, t, n=401, span=7.0):
    """Independent fine-grid integration over the HDV's Gaussian position (its lane frame)."""
    xh, yh, psi_h = hdv
    cov = hdv_covariance(t, lane, math.atan2(yh, xh), P)
    s_n = math.sqrt(cov[0, 0])
    s_t = P.geometry.ring_radius[lane] * math.sqrt(cov[1, 1])
    u = -span + 2 * span * (np.arange(n) + 0.5) / n
    uu, ww = (a.ravel() for a in np.meshgrid(u, u))
    wt = np.exp(-0.5 * (uu ** 2 + ww ** 2))
    tx, ty = math.cos(psi_h), math.sin(psi_h)  # phi_h = 0: heading along the lane
    dx = uu * s_n * ty + ww * s_t * tx
    dy = -uu * s_n * tx + ww * s_t * ty
    reach, v_bound = reachable_set(t, P)
    inside = dx ** 2 + dy ** 2 <= reach ** 2
    cb = _corners(xh, yh, psi_h)[None] + np.stack([dx, dy], -1)[:, None, :]
    hit = (_np_rect_distance(_corners(*cav), cb) < d_safe) & inside
    s_v = math.sqrt(cov[2, 2])
    cdf = lambda z: 0.5 * math.erfc(-z / math.sqrt(2))  # noqa: E731
    speed = cdf((v_bound - v_h) / s_v) - cdf((-v_bound - v_h) / s_v)
    return float((wt * hit).sum() / wt.sum()) * speed


def _ours(cav, hdv, v_h, lane, d_safe, t, params=P):
    return collision_probability(A([cav[0]]), A([cav[1]]), A([cav[2]]), A([hdv[0]]),
                                 A([hdv[1]]), A([hdv[2]]), A([0.0]), A([v_h]), A([lane]),
                                 A([d_safe]), t, params)[0]


TH = math.pi / 4
C_CASES = [
    # (CAV pose, HDV pose, HDV speed, HDV lane, d_safe, t)
    (ring_pose(TH, R_OUT), ring_pose(TH - (L + 4.0) / R_OUT, R_OUT), 6.0, 1, 4.0, 1.6),
    (ring_pose(TH, R_IN), ring_pose(TH - 6.5 / R_OUT, R_OUT), 6.0, 1, 2.6, 1.6),
    ((30.0, -4.0, 0.0), (25.5, -8.5, math.pi / 4), 6.0, 0, 1.9, 1.6),
    (ring_pose(TH, R_OUT), ring_pose(TH - (L + 4.1) / R_OUT, R_OUT), 6.0, 1, 4.0, 4.0),
    (ring_pose(TH, R_IN), ring_pose(TH - 6.0 / R_OUT, R_OUT), 6.0, 1, 2.6, 12.0),
    (ring_pose(TH, R_OUT), ring_pose(TH - (L + 4.0) / R_OUT, R_OUT), 10.0, 1, 4.0, 1.6),
]


@pytest.mark.parametrize("case", C_CASES)
def test_collision_probability_matches_grid_integration(case):
    exact = _grid_probability(*case)
    assert 0.05 < exact < 0.99  # a configuration on the edge of the collision region
    assert _ours(*case) == pytest.approx(exact, abs=0.02)


def test_collision_probability_far_deep_and_deterministic():
    far = (ring_pose(TH, R_OUT), ring_pose(TH - 20.0 / R_OUT, R_OUT), 6.0, 1, 4.0, 1.6)
    assert _ours(*far) == 0.0
    deep = (ring_pose(TH, R_OUT), ring_pose(TH - (L + 1.0) / R_OUT, R_OUT), 6.0, 1, 4.0, 1.6)
    assert _ours(*deep) == pytest.approx(1.0)
    det = MODEL_PARAMS["deterministic"]
    assert _ours(*C_CASES[0][:-1], 1.6, det) == 1.0  # nominal within d_safe
    assert _ours(*far[:-1], 1.6, det) == 0.0


def test_collision_probability_is_deterministic():
    a = [_ours(*c) for c in C_CASES]
    np.random.default_rng(0).standard_normal(100)  # no hidden generator
    assert [_ours(*c) for c in C_CASES] == a


# -- prediction and assess ------------------------------------------------------------------


def test_prediction_is_the_simulator_without_noise():
    state = initial_state(P, np.random.default_rng(3))
    f, i = predict_nominal(state, P)
    assert f.shape == (9, *state.f.shape)
    quiet = apply_overrides(P, {"noise_model": "none"})
    ref = state
    rng = np.random.default_rng(0)
    for k in range(8):
        ref = step(ref, Controls.idle(state.n), quiet, rng)
        assert np.array_equal(f[k + 1], ref.f)
        assert np.array_equal(i[k + 1], ref.i)


def scene(*vehicles, params=P):
    """``vehicles``: (lane, theta, speed, is_cav, e) on the ring."""
    w = WorldState.empty(len(vehicles))
    agent = 0
    for v, (lane, theta, speed, is_cav, e) in enumerate(vehicles):
        radius = params.geometry.ring_radius[lane]
        place(w, v, params, stage=RING, arm_in=0, arm_out=2, lane=lane, s=theta * radius,
              speed=speed, is_cav=is_cav, e=e, agent=agent if is_cav else -1)
        agent += int(is_cav)
    return w


def test_assess_lone_cav_is_safe():
    rep = assess(scene((0, FREE, 6.0, True, 0.0)), P)
    assert rep.i.shape == (0,)
    assert rep.safe.tolist() == [True]
    assert rep.all_safe
    assert rep.failures(0) == ()
    assert rep.d_c2b[0] == pytest.approx(1.1)
    assert rep.phi_c2b[0] == 0.0


def test_assess_cavs_one_metre_apart_and_overlapping():
    w = WorldState.empty(2)
    for v, s in enumerate((10.0, 10.0 + L + 1.0)):  # nose to tail on a straight entry lane
        place(w, v, P, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=s, speed=6.0,
              is_cav=True, agent=v)
    rep = assess(w, P)
    assert rep.kind.tolist() == [KIND_C2C]
    assert rep.d[0] == pytest.approx(1.0)
    assert rep.d_safe[0] == pytest.approx(2.0)  # no zone: d_min
    assert rep.r_inst[0] == pytest.approx(math.exp(0.5))
    assert math.isnan(rep.c_ih[0])
    assert rep.safe.tolist() == [False, False]
    assert rep.failures(0) == ("cc",) and rep.failures(1) == ("cc",)
    assert (rep.failed == FAIL_CC).all()
    rep = assess(scene((0, FREE, 6.0, True, 0.0), (0, FREE + 2.0 / R_IN, 6.0, True, 0.0)), P)
    assert rep.d[0] == 0.0
    assert rep.r_inst[0] == pytest.approx(math.e)
    assert not rep.safe.any()


def test_assess_cav_next_to_hdv():
    rep = assess(scene((0, FREE, 6.0, True, 0.0), (1, FREE, 6.0, False, 0.0)), P)
    assert rep.kind.tolist() == [KIND_C2H]
    assert rep.d[0] == pytest.approx(R_OUT - R_IN - W)
    assert rep.d_safe[0] == pytest.approx(2.0 * 1.3 * 2.0)  # lanes differ, ring annulus
    assert rep.r_inst[0] == pytest.approx(math.exp((5.2 - 2.2) / 5.2))
    assert rep.c_ih[0] == pytest.approx(1.0)
    assert rep.threshold[0] == 0.6
    assert rep.q[0] == pytest.approx(0.6 * rep.r_inst[0] + 2.6 * rep.r_temp[0] + 0.6)
    assert rep.cav.tolist() == [0]  # HDVs get no verdict
    assert rep.failures(0) == ("ch",)
    assert rep.failed[0] == FAIL_CH
    with pytest.raises(KeyError, match="not an active CAV"):
        rep.failures(1)


PARALLEL = apply_overrides(P, {"parallel_lane_d_safe": 1.0})


def side(a, b, params=PARALLEL):
    """:func:`side_by_side` of two vehicles ``a, b``: (stage, arm_in, arm_out, lane) each."""
    w = WorldState.empty(2)
    for v, (stage, arm_in, arm_out, lane) in enumerate((a, b)):
        place(w, v, P, stage=stage, arm_in=arm_in, arm_out=arm_out, lane=lane, s=2.0,
              speed=5.0, is_cav=v == 0, agent=0 if v == 0 else -1)
    return side_by_side(w.i, 0, 1, safety_vector(params))


def test_side_by_side_parallel_is_the_two_lanes_of_one_section():
    sp = safety_vector(PARALLEL)

    def parallel(a, b, params=PARALLEL):
        return side(a, b, params) == SIDE_PARALLEL

    assert parallel((RING, 0, 2, 0), (RING, 1, 3, 1))  # any two on the two ring lanes
    assert not parallel((RING, 0, 2, 0), (RING, 1, 3, 1), P)  # the option off
    assert not parallel((RING, 0, 2, 1), (RING, 1, 3, 1))  # one lane
    for stage in (ENTRY_LINE, ENTRY_ARC):
        assert parallel((stage, 0, 2, 0), (stage, 0, 3, 1))
        assert not parallel((stage, 0, 2, 0), (stage, 1, 2, 1))  # two arms
    for stage in (EXIT_ARC, EXIT_LINE):
        assert parallel((stage, 0, 2, 0), (stage, 1, 2, 1))
        assert not parallel((stage, 0, 2, 0), (stage, 0, 3, 1))
    assert not parallel((ENTRY_ARC, 0, 2, 1), (RING, 1, 3, 0))  # a merge, not a section
    assert sp[S_PAR_D_SAFE] == 1.0


def test_assess_cav_next_to_hdv_on_parallel_lanes():
    # test_assess_cav_next_to_hdv with the option: d_safe 1 m for the 2.2 m side gap.
    rep = assess(scene((0, FREE, 6.0, True, 0.0), (1, FREE, 6.0, False, 0.0)), PARALLEL)
    assert rep.d[0] == pytest.approx(R_OUT - R_IN - W)
    assert rep.d_safe[0] == pytest.approx(1.0)
    assert rep.r_inst[0] == pytest.approx(math.exp((1.0 - 2.2) / 1.0))
    assert rep.r_temp[0] == 0.0
    assert rep.c_ih[0] < 1e-12
    assert rep.failures(0) == ()
    # Angled 0.2 rad towards each other (relative to the lane): the heading factor.
    w = scene((0, FREE, 6.0, True, 0.0), (1, FREE, 6.0, False, 0.0))
    w.f[F_PHI, 0] = 0.1
    w.f[F_PHI, 1] = -0.1
    assert assess(w, PARALLEL).d_safe[0] == pytest.approx(1.0 * (1.0 + 0.5 * 0.2 / math.pi))


def test_parallel_lane_d_safe_holds_only_while_the_prediction_keeps_them_parallel():
    # An HDV on the outer ring lane 3 m before its exit, a CAV beside it on the inner lane
    # going on to the next arm: on parallel lanes now, not once the HDV is predicted on its
    # exit arc.
    theta = PARALLEL.geometry.diverge_theta[2, 1] - 3.0 / R_OUT
    w = WorldState.empty(2)
    for v, (lane, arm_out) in enumerate(((0, 3), (1, 2))):
        place(w, v, PARALLEL, stage=RING, arm_in=0, arm_out=arm_out, lane=lane,
              s=theta * PARALLEL.geometry.ring_radius[lane], speed=6.0, is_cav=v == 0,
              agent=0 if v == 0 else -1)
    sp = safety_vector(PARALLEL)
    fp, ip = predict_nominal(w, PARALLEL)
    kinds = [side_by_side(ip[k], 0, 1, sp) == SIDE_PARALLEL for k in range(fp.shape[0])]
    assert kinds[0] and not kinds[-1]
    f = w.f
    nz = zone_count(f[F_X, [0]], f[F_Y, [0]], f[F_X, [1]], f[F_Y, [1]], PARALLEL)
    table = dsafe(6.0, 6.0, f[F_PSI, 0], f[F_PSI, 1], 0, 1, nz[0], PARALLEL)
    want = 0.0
    for k in range(1, fp.shape[0]):
        d_k = pair_distance(fp[k, F_X, [0]], fp[k, F_Y, [0]], fp[k, F_PSI, [0]],
                            fp[k, F_X, [1]], fp[k, F_Y, [1]], fp[k, F_PSI, [1]], PARALLEL)[0]
        ds_k = 1.0 if kinds[k] else table
        want += max(0.0, 1.0 - d_k / ds_k) ** 2 / (1.0 + k)
    rep = assess(w, PARALLEL)
    assert rep.d_safe[0] == pytest.approx(1.0)
    assert rep.r_temp[0] == pytest.approx(want / (fp.shape[0] - 1), rel=1e-12)
    assert rep.r_temp[0] > 0.0  # the exiting HDV is within the Table II d_safe


OPPOSITE = apply_overrides(P, {"opposite_lane_d_safe": 1.0})


def test_side_by_side_opposite_is_one_arms_entry_and_exit():
    for entry in (ENTRY_LINE, ENTRY_ARC):
        for leave in (EXIT_ARC, EXIT_LINE):
            for lanes in ((0, 0), (0, 1), (1, 0)):
                a = (entry, 1, 3, lanes[0])
                b = (leave, 2, 1, lanes[1])  # leaving on arm 1, where the first enters
                assert side(a, b, OPPOSITE) == side(b, a, OPPOSITE) == SIDE_OPPOSITE
                assert side(a, b, PARALLEL) == SIDE_NONE  # the other option only
                assert side(a, (leave, 1, 2, lanes[1]), OPPOSITE) == SIDE_NONE  # two arms
    assert side((ENTRY_LINE, 1, 3, 0), (ENTRY_LINE, 1, 2, 1), OPPOSITE) == SIDE_NONE
    assert side((EXIT_LINE, 0, 1, 0), (EXIT_LINE, 2, 1, 1), OPPOSITE) == SIDE_NONE
    assert side((RING, 0, 1, 0), (EXIT_ARC, 2, 1, 0), OPPOSITE) == SIDE_NONE
    both = apply_overrides(OPPOSITE, {"parallel_lane_d_safe": 1.0})
    assert side((ENTRY_LINE, 1, 3, 0), (ENTRY_LINE, 1, 2, 1), both) == SIDE_PARALLEL
    assert side((ENTRY_LINE, 1, 3, 0), (EXIT_LINE, 3, 1, 0), both) == SIDE_OPPOSITE


def test_assess_cav_entering_beside_hdv_leaving_with_opposite_lane_d_safe():
    # A CAV on arm 0's left entry lane at 3 m/s beside an HDV on its left exit lane at 5 m/s
    # (4 m centre to centre, 2.2 m side gap): Table II's d_safe is 2 (1 + 0.5 x 2 / 6) x 1.5
    # = 3.5 m (the opposite headings a difference of pi), the option's 1 m.
    def pair(params, phi_cav=0.0, phi_hdv=0.0):
        w = WorldState.empty(2)
        place_oncoming_pair(w, params)
        w.f[F_PHI, 0] = phi_cav
        w.f[F_PHI, 1] = phi_hdv
        return assess(w, params)

    table = pair(P)
    assert table.d[0] == pytest.approx(2.2)
    assert table.d_safe[0] == pytest.approx(3.5)
    assert table.failures(0) == ("ch",)
    rep = pair(OPPOSITE)
    assert rep.d[0] == pytest.approx(2.2)
    assert rep.d_safe[0] == pytest.approx(1.0)
    assert rep.r_inst[0] == pytest.approx(math.exp((1.0 - 2.2) / 1.0) * (1.0 + 2.0 / 10.0))
    assert rep.failures(0) == ()
    # Both turned 0.1 rad left, towards each other: the heading factor; one left and one
    # right, both the same way in the world: none.
    assert pair(OPPOSITE, 0.1, 0.1).d_safe[0] == pytest.approx(1.0 + 0.5 * 0.2 / math.pi)
    assert pair(OPPOSITE, 0.1, -0.1).d_safe[0] == pytest.approx(1.0)


def test_assess_cav_near_the_edge():
    rep = assess(scene((1, FREE, 6.0, True, 0.9)), P)
    assert rep.d_c2b[0] == pytest.approx(26.0 - math.hypot(R_OUT + 0.9 + W / 2, L / 2))
    assert rep.phi_c2b[0] == -math.inf
    assert rep.failures(0) == ("c2b",)
    assert rep.failed[0] == FAIL_C2B


def test_assess_far_pair_and_inactive_slots():
    w = scene((0, FREE, 6.0, True, 0.0), (0, FREE + math.pi, 6.0, True, 0.0),
              (1, FREE + 1.0, 6.0, False, 0.0))
    w.i[I_STATUS, 2] = EXITED
    rep = assess(w, P)
    assert rep.i.tolist() == [0] and rep.j.tolist() == [1]
    assert rep.d[0] == pytest.approx(2 * (R_IN - W / 2), abs=0.05)
    assert rep.r_inst[0] == pytest.approx(math.exp((rep.d_safe[0] - rep.d[0]) / rep.d_safe[0]))
    assert rep.r_temp[0] == 0.0
    assert rep.all_safe
    assert math.isnan(rep.d_c2b[2]) and rep.phi_c2b[2] == 0.0


def closing_scene(params=P):
    """A CAV at 9 m/s closing on a slow HDV ahead, a second CAV beside, an HDV far away."""
    return scene((1, FREE, 9.0, True, 0.0), (1, FREE + (L + 9.0) / R_OUT, 2.0, False, 0.0),
                 (0, FREE + 0.05, 6.0, True, 0.0), (0, FREE + math.pi, 6.0, False, 0.0),
                 params=params)


def test_assess_matches_the_single_quantity_functions():
    w = closing_scene()
    rep = assess(w, P)
    f, i = predict_nominal(w, P)
    assert rep.i.tolist() == [0, 0, 0, 2, 2]
    assert rep.j.tolist() == [1, 2, 3, 1, 3]
    assert rep.kind.tolist() == [KIND_C2H, KIND_C2C, KIND_C2H, KIND_C2H, KIND_C2H]
    pi, pj = rep.i, rep.j
    d_pred = np.stack([pair_distance(f[k, F_X, pi], f[k, F_Y, pi], f[k, F_PSI, pi],
                                     f[k, F_X, pj], f[k, F_Y, pj], f[k, F_PSI, pj], P)
                       for k in range(1, 9)])
    assert np.allclose(temporal_risk(d_pred, rep.d_safe), rep.r_temp, atol=1e-12)
    assert rep.r_temp[0] > 0.0  # the closing pair
    h = rep.kind == KIND_C2H
    c = np.stack([collision_probability(f[k, F_X, pi[h]], f[k, F_Y, pi[h]], f[k, F_PSI, pi[h]],
                                        f[k, F_X, pj[h]], f[k, F_Y, pj[h]], f[k, F_PSI, pj[h]],
                                        f[k, F_PHI, pj[h]], f[k, F_V, pj[h]],
                                        i[k, I_LANE, pj[h]], rep.d_safe[h], k * 0.2, P)
                  for k in range(1, 9)]).max(0)
    assert np.allclose(c, rep.c_ih[h], atol=1e-12)
    assert 0.0 < rep.c_ih[0] <= 1.0
    assert np.allclose(rep.q[h], q_ch(rep.r_inst[h], rep.r_temp[h], rep.c_ih[h], P))
    assert np.allclose(rep.q[~h], q_cc(rep.r_inst[~h], rep.r_temp[~h], P))
    assert np.array_equal(rep.violated, rep.q > rep.threshold)
    det = make_params("case2", uncertainty_model="deterministic")
    assert set(assess(closing_scene(det), det).c_ih[h].tolist()) <= {0.0, 1.0}


def test_assess_snapshot_and_errors():
    env = roundabout_env.parallel_env("case2")
    env.reset(seed=5)
    snap = env.snapshot()
    rep = assess(snap)
    assert rep.agent.tolist() == list(range(4))
    assert len(rep.i) == 6 + 16  # 4 CAVs and 4 HDVs: C2C pairs once, every C2H pair
    assert (rep.phi_c2b <= 0).all() and np.isfinite(rep.q).all() and (rep.q >= 0).all()
    again = assess(snap)
    assert np.array_equal(rep.pair_values, again.pair_values, equal_nan=True)
    with pytest.raises(ValueError, match="needs params"):
        assess(snap.state)


def test_one_vehicle_assessment_is_its_rows_of_the_full_one():
    """assess_vehicle_kernel (the fallbacks' and the shield's) gives, for each vehicle, the
    full assessment's rows of exactly that vehicle's pairs and its C2B distance, bit for bit;
    assess_from_prediction gives the full assessment itself, and so does
    assess_rest_from_prediction given one vehicle's part (the MCTS's expansion)."""
    from roundabout_env.safety.assessment import (
        assess_from_prediction,
        assess_kernel,
        assess_rest_from_prediction,
        assess_vehicle_kernel,
    )
    from roundabout_env.safety.params import nominal_kernel, safety_vector

    env = roundabout_env.parallel_env("penetration", n_cav=6, n_hdv=4, hdv_on_ring=2)
    env.reset(seed=4)
    checked = 0
    for _ in range(30):
        snap = env.snapshot()
        params = snap.params
        geo = params.geometry.kernel_arrays
        kp, sp, horizon = nominal_kernel(params), safety_vector(params), params.safety.horizon
        st_ = snap.state
        idx, out, veh, cavs = assess_kernel(st_.f, st_.i, st_.t, *geo, kp, sp, horizon)
        fpred, ipred = predict_nominal(st_, params)
        again = assess_from_prediction(st_.f, st_.i, fpred, ipred, geo[3], geo[4], geo[5], sp)
        for a, b in zip((idx, out, veh, cavs), again, strict=True):
            assert np.array_equal(a, b, equal_nan=True)
        for slot in range(st_.n):
            vidx, vout, d_c2b = assess_vehicle_kernel(st_.f, st_.i, st_.t, *geo, kp, sp,
                                                      horizon, slot)
            mine = (idx[0] == slot) | (idx[1] == slot)
            assert np.array_equal(vidx, idx[:, mine])
            assert np.array_equal(vout, out[:, mine], equal_nan=True)
            assert np.array_equal(d_c2b, veh[0, slot], equal_nan=True)
            rest = assess_rest_from_prediction(st_.f, st_.i, fpred, ipred, geo[3], geo[4],
                                               geo[5], sp, slot, vout, d_c2b)
            for a, b in zip((idx, out, veh, cavs), rest, strict=True):
                assert np.array_equal(a, b, equal_nan=True)
            checked += vidx.shape[1]
        env.step({a: 7 for a in env.agents})
    assert checked > 300
