"""Driver types and failure modes: drawn at their configured rates, and each one acts."""

import math

import numpy as np
import pytest

from roundabout_env.dynamics import Controls, driver_decisions, step
from roundabout_env.geometry import ENTRY_ARC, ENTRY_LINE, RING, SEG_LEN
from roundabout_env.scenarios import initial_state, make_params
from roundabout_env.state import (
    F_COMMIT_AGE,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_V0,
    I_COMMITTED,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PLAN_LANE,
    I_STATUS,
    I_TRAITS,
    TRAIT_CARELESS_LC,
    TRAIT_FORCED_ENTRY,
    TRAIT_SKIP_EXIT_LC,
    WAITING,
    WorldState,
)
from tests.conftest import place, seg_id

RATES = {"forced_entry_share": 0.3, "careless_lc_share": 0.2, "skip_exit_lc_share": 0.5,
         "type_shares": (0.3, 0.3, 0.4), "exit_lane_change_prob": 0.5,
         "reaction_delay": 0.4}


def _drivers(**overrides):
    """The HDV columns of 30 demand worlds (900 veh/h per arm, 120 s of arrivals)."""
    params = make_params("demand", flow=900.0, cav_share=0.1, **overrides)
    f, i = [], []
    for seed in range(30):
        st = initial_state(params, np.random.default_rng(seed))
        hdv = st.i[I_IS_CAV] == 0
        f.append(st.f[:, hdv])
        i.append(st.i[:, hdv])
    return params, np.concatenate(f, axis=1), np.concatenate(i, axis=1)


def _within(observed: float, p: float, n: int) -> bool:
    """``observed`` within four binomial standard errors of ``p``."""
    return abs(observed - p) <= 4.0 * math.sqrt(p * (1.0 - p) / n)


def test_driver_types_and_failure_modes_are_drawn_at_their_configured_rates():
    params, f, i = _drivers(**RATES)
    n = f.shape[1]
    assert n > 2000
    for kind, share in enumerate(RATES["type_shares"]):
        assert _within(np.mean(i[I_DRIVER_TYPE] == kind), share, n)
    traits = i[I_TRAITS]
    assert _within(np.mean(traits & TRAIT_FORCED_ENTRY > 0), 0.3, n)
    assert _within(np.mean(traits & TRAIT_CARELESS_LC > 0), 0.2, n)
    changers = i[I_PLAN_LANE] != i[I_LANE]
    assert _within(np.mean(traits[changers] & TRAIT_SKIP_EXIT_LC > 0), 0.5, changers.sum())
    assert not np.any(traits[~changers] & TRAIT_SKIP_EXIT_LC)
    h = params.hdv
    # The reaction time is uniform in [min, max] plus the extra delay.
    assert f[F_REACTION].min() >= h.reaction_time_min + 0.4
    assert f[F_REACTION].max() <= h.reaction_time_max + 0.4
    assert f[F_REACTION].mean() == pytest.approx(0.5 * (0.7 + 1.5) + 0.4, abs=0.02)
    # Each type's headway and its shifted critical gap.
    for kind in range(3):
        mine = i[I_DRIVER_TYPE] == kind
        np.testing.assert_allclose(f[F_HEADWAY, mine], h.time_headway
                                   * h.type_headway_factor[kind])
        shift = h.type_crit_gap_shift[kind]
        assert f[F_CRIT_GAP, mine].min() >= h.crit_gap_min + shift
        assert f[F_CRIT_GAP, mine].max() <= h.crit_gap_max + shift
        v0 = f[F_V0, mine] / (h.v0_mean * h.type_v0_factor[kind])
        assert v0.min() >= 1.0 - h.v0_spread and v0.max() <= 1.0 + h.v0_spread


def test_defaults_draw_no_failure_mode_when_the_shares_are_zero():
    _, _, i = _drivers(forced_entry_share=0.0, careless_lc_share=0.0, skip_exit_lc_share=0.0)
    assert not np.any(i[I_TRAITS])


def _yield_line_scene(params, traits: int):
    """An HDV 6 m before the right-lane yield line of arm 0, stopping unless it accepts; a
    CAV on the outer ring lane 3.75 s (30 m at 8 m/s) from the merge point."""
    geo = params.geometry
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=1, lane=1,
          s=geo.seg[seg_id(ENTRY_LINE, 0, 1), SEG_LEN] - 6.0, speed=4.0, is_cav=False,
          crit_gap=3.0, traits=traits)
    place(st, 1, params, stage=RING, arm_in=3, arm_out=2, lane=1,
          s=24.0 * geo.merge_theta[0, 1] + 2 * math.pi * 24.0 - 30.0, speed=8.0,
          is_cav=True, agent=0)
    return st


def test_a_driver_who_forces_entries_takes_a_gap_a_normal_driver_refuses(params):
    rng = np.random.default_rng(0)
    normal = step(_yield_line_scene(params, 0), Controls.idle(2), params, rng)
    forced = step(_yield_line_scene(params, TRAIT_FORCED_ENTRY), Controls.idle(2), params, rng)
    assert normal.i[I_COMMITTED, 0] == 0
    assert forced.i[I_COMMITTED, 0] == 1


def _merge_scene(params, reaction: float, commit_age: float, with_cav: bool = True):
    """A circulating HDV 25 m before arm 1's outer merge point; a committed CAV on arm 1's
    right entry arc, nearer the point (14 m), far enough ahead that the HDV can stop behind
    it at ``yield_decel_max`` once it has reacted (``hdv.keeps_priority``)."""
    geo = params.geometry
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=3, lane=1,
          s=24.0 * geo.merge_theta[1, 1] - 25.0, speed=6.0, is_cav=False, reaction=reaction)
    place(st, 1, params, stage=ENTRY_ARC, arm_in=1, arm_out=2, lane=1, s=1.0, speed=4.0,
          is_cav=True, agent=0)
    st.i[I_COMMITTED, 1] = 1
    st.f[F_COMMIT_AGE, 1] = commit_age
    if not with_cav:
        st.i[I_STATUS, 1] = WAITING
    return st


def test_a_circulating_driver_reacts_to_a_committed_vehicle_only_after_its_reaction_time(
        params):
    alone = driver_decisions(_merge_scene(params, 0.0, 0.0, with_cav=False), params)[0][0]
    reacted = driver_decisions(_merge_scene(params, 1.0, 1.2), params)[0][0]
    late = driver_decisions(_merge_scene(params, 1.0, 0.4), params)[0][0]
    assert reacted < alone - 0.5
    assert late == alone


def test_commit_age_counts_the_time_since_commitment(params):
    st = _merge_scene(params, 0.0, 0.0)
    st.f[F_COMMIT_AGE, 1] = 0.0
    out = step(st, Controls.idle(2), params, np.random.default_rng(0))
    assert out.f[F_COMMIT_AGE, 1] == pytest.approx(params.dynamics.dt)
    assert out.f[F_COMMIT_AGE, 0] == 0.0


def _lane_change_scene(params, traits: int):
    """An HDV on the inner lane planning the outer one, 30 m before its diverge point; a
    car on the outer lane 6 m behind (inside the 10 m rear gap, clear of a car length)."""
    st = WorldState.empty(2)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0 * 1.3, speed=5.0,
          is_cav=False, traits=traits)
    st.i[I_PLAN_LANE, 0] = 1
    place(st, 1, params, stage=RING, arm_in=0, arm_out=3, lane=1, s=24.0 * 1.3 - 6.0,
          speed=5.0, is_cav=False)
    return st


def test_a_careless_driver_changes_lane_into_a_rear_gap_a_careful_one_refuses(params):
    rng = np.random.default_rng(0)
    careful = step(_lane_change_scene(params, 0), Controls.idle(2), params, rng)
    careless = step(_lane_change_scene(params, TRAIT_CARELESS_LC), Controls.idle(2), params,
                    rng)
    assert careful.i[I_LC_RESULT, 0] == -1 and careful.i[I_LANE, 0] == 0
    assert careless.i[I_LC_RESULT, 0] == 1 and careless.i[I_LANE, 0] == 1


def test_a_driver_who_skips_the_exit_lane_change_stays_inside_and_cuts_across(params):
    st = _lane_change_scene(params, TRAIT_SKIP_EXIT_LC)
    st.i[I_STATUS, 1] = WAITING  # a free outer lane: a careful driver would move over
    assert driver_decisions(st, params)[1][0] == 0
    careful = _lane_change_scene(params, 0)
    careful.i[I_STATUS, 1] = WAITING
    assert driver_decisions(careful, params)[1][0] == 1
    # At its exit, with a car on the outer lane about to pass, it does not yield.
    geo = params.geometry
    for traits, yields in ((0, True), (TRAIT_SKIP_EXIT_LC, False)):
        ex = WorldState.empty(2)
        place(ex, 0, params, stage=RING, arm_in=0, arm_out=2, lane=0,
              s=20.0 * geo.diverge_theta[2, 0] - 5.0, speed=4.0, is_cav=False, traits=traits)
        place(ex, 1, params, stage=RING, arm_in=0, arm_out=3, lane=1,
              s=24.0 * geo.diverge_theta[2, 1] - 8.0, speed=6.0, is_cav=False)
        accel = driver_decisions(ex, params)[0][0]
        assert (accel < -1.0) == yields
