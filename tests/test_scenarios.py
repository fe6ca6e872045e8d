"""Fixed-count presets: who starts where, and the arrivals timed to meet circulating vehicles."""

from collections import Counter

import numpy as np
import pytest

import planners
from roundabout_env.episode import episode_seed, run_episode
from roundabout_env.geometry import (
    CF_IS_EXIT,
    CF_MAJOR_S,
    CF_MAJOR_SEG,
    CF_MINOR_S,
    CF_MINOR_SEG,
    ENTRY_ARC,
    ENTRY_LINE,
    RING,
    SEG_LEN,
    seg_id,
)
from roundabout_env.scenarios import (
    RingVisit,
    entry_visit,
    initial_state,
    make_params,
    meeting_arrival,
)
from roundabout_env.state import (
    ACTIVE,
    F_RING_EXIT_S,
    F_S,
    F_SPAWN_TIME,
    F_V,
    I_AGENT,
    I_ARM_IN,
    I_IS_CAV,
    I_LANE,
    I_STAGE,
    I_STATUS,
    WAITING,
    WorldState,
)
from roundabout_env.streams import WORLD, generator

SEEDS = range(60)


def _state(scenario: str, seed: int, **overrides) -> WorldState:
    params = make_params(scenario, **overrides)
    return initial_state(params, generator(episode_seed(0, seed), WORLD))


def _yield_arrival(st: WorldState, v: int, geo) -> float:
    """When entering vehicle ``v`` reaches its yield line at its start speed [s]."""
    length = geo.seg[seg_id(ENTRY_LINE, int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v])), SEG_LEN]
    return float(st.f[F_SPAWN_TIME, v] + (length - st.f[F_S, v]) / st.f[F_V, v])


@pytest.mark.parametrize(("scenario", "n_cav", "n_hdv", "cav_ring", "hdv_ring"),
                         [("case1", 4, 0, 2, 0), ("case2", 4, 4, 0, 2)])
def test_counts_penetration_and_starts(scenario, n_cav, n_hdv, cav_ring, hdv_ring):
    sc = make_params(scenario).scenario
    assert sc.arrival == "meet"
    for seed in SEEDS:
        st = _state(scenario, seed)
        is_cav = st.i[I_IS_CAV] == 1
        on_ring = st.i[I_STAGE] == RING
        assert (is_cav.sum(), (~is_cav).sum()) == (n_cav, n_hdv)
        assert ((on_ring & is_cav).sum(), (on_ring & ~is_cav).sum()) == (cav_ring, hdv_ring)
        assert sorted(st.i[I_AGENT, is_cav]) == list(range(n_cav))
        assert np.all(st.i[I_STATUS, on_ring] == ACTIVE)
        # Every agent is in the world from the start (baselines.core_world needs it).
        assert np.all(st.i[I_STATUS, is_cav] == ACTIVE)
        # The entering CAVs come from distinct arms.
        entering_cav_arms = st.i[I_ARM_IN, is_cav & ~on_ring]
        assert len(set(entering_cav_arms)) == entering_cav_arms.size
        entering = np.flatnonzero(~on_ring)
        assert np.all(st.i[I_STAGE, entering] == ENTRY_LINE)
        waiting = entering[st.i[I_STATUS, entering] == WAITING]
        assert np.all(st.f[F_SPAWN_TIME, waiting] > 0) and np.all(st.f[F_S, waiting] == 0)


@pytest.mark.parametrize("scenario", ["case1", "case2", "penetration"])
def test_no_two_vehicles_start_too_close(scenario):
    params = make_params(scenario)
    spacing = params.scenario.start_spacing
    radius = params.geometry.ring_radius
    for seed in SEEDS:
        st = _state(scenario, seed)
        active = np.flatnonzero(st.i[I_STATUS] == ACTIVE)
        for a in active:
            for b in active[active > a]:
                same_lane = st.i[I_LANE, a] == st.i[I_LANE, b]
                if st.i[I_STAGE, a] == st.i[I_STAGE, b] == RING and same_lane:
                    circ = 2 * np.pi * radius[st.i[I_LANE, a]]
                    gap = abs((st.f[F_S, a] - st.f[F_S, b] + circ / 2) % circ - circ / 2)
                    assert gap >= spacing - 1e-9
                elif st.i[I_STAGE, a] == st.i[I_STAGE, b] == ENTRY_LINE and same_lane \
                        and st.i[I_ARM_IN, a] == st.i[I_ARM_IN, b]:
                    assert abs(st.f[F_S, a] - st.f[F_S, b]) >= spacing - 1e-9


@pytest.mark.parametrize("scenario", ["case1", "case2"])
def test_the_draw_is_a_function_of_the_seed(scenario):
    a, b, c = _state(scenario, 3), _state(scenario, 3), _state(scenario, 4)
    assert np.array_equal(a.f, b.f) and np.array_equal(a.i, b.i)
    assert not np.array_equal(a.f, c.f)


def _meetings(st: WorldState, v: int, geo, visits: list[RingVisit]) -> list[float]:
    """Every yield-line arrival of ``v`` that puts it on a conflict point with a visit [s]."""
    sid = seg_id(ENTRY_ARC, int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v]))
    out = []
    for row in geo.conflicts:
        if row[CF_MINOR_SEG] != sid or row[CF_IS_EXIT]:
            continue
        lane = int(row[CF_MAJOR_SEG])
        for visit in visits:
            t = visit.pass_time(lane, row[CF_MAJOR_S], geo.seg[seg_id(RING, 0, lane), SEG_LEN])
            if t is not None:
                out.append(t - row[CF_MINOR_S] / st.f[F_V, v])
    return out


def _latest(st: WorldState, v: int, sc, geo) -> float:
    """The latest arrival a meeting of ``v`` may be timed for [s]."""
    if not st.i[I_IS_CAV, v]:
        return sc.meet_horizon
    length = geo.seg[seg_id(ENTRY_LINE, int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v])), SEG_LEN]
    return min(sc.meet_horizon, length / st.f[F_V, v] - sc.meet_jitter)


def _arrivals(scenario: str, **overrides) -> list[tuple[float | None, bool, float, bool]]:
    """Every entering vehicle's arrival, against the meetings it could be timed for.

    Returns:
        Per entering vehicle: its arrival minus the nearest meeting with a vehicle placed
        before it (``None`` if none) [s]; whether one of those meetings lies in the window
        ``[start_dist_min / speed, latest]`` (:func:`_latest`); its distance to the yield line
        [m]; whether an entering vehicle placed before it uses the same entry lane (it may
        have had to start behind that one).
    """
    params = make_params(scenario, **overrides)
    sc, geo = params.scenario, params.geometry
    out = []
    for seed in SEEDS:
        st = _state(scenario, seed, **overrides)
        ring = np.flatnonzero(st.i[I_STAGE] == RING)
        visits = [RingVisit(int(st.i[I_LANE, v]), float(st.f[F_S, v]),
                            float(st.f[F_RING_EXIT_S, v]), 0.0, float(st.f[F_V, v]))
                  for v in ring]
        lanes: set[tuple[int, int]] = set()
        for v in np.flatnonzero(st.i[I_STAGE] != RING):
            lane = (int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v]))
            arrival = _yield_arrival(st, v, geo)
            meetings = _meetings(st, v, geo, visits)
            earliest = sc.start_dist_min / st.f[F_V, v]
            out.append((min((arrival - m for m in meetings), key=abs) if meetings else None,
                        any(earliest <= m <= _latest(st, v, sc, geo) for m in meetings),
                        arrival * float(st.f[F_V, v]), lane in lanes))
            lanes.add(lane)
            visits.append(entry_visit(st, v, geo, arrival))
    return out


@pytest.mark.parametrize("scenario", ["case1", "case2"])
def test_entering_vehicles_are_timed_to_meet_circulating_ones(scenario):
    sc = make_params(scenario).scenario
    arrivals = _arrivals(scenario, meet_jitter=0.0)
    meetable = [offset for offset, allowed, _, _ in arrivals if allowed]
    # Every vehicle with a meeting in the window is timed for one, unless it had to start
    # behind a vehicle of its lane (case2 only: in case1 each entry lane has one vehicle).
    assert len(meetable) >= 0.3 * len(arrivals)
    alone = [offset for offset, allowed, _, shared in arrivals if allowed and not shared]
    assert len(alone) >= 0.5 * len(meetable)
    assert all(abs(offset) < 1e-9 for offset in alone)
    if scenario == "case1":
        assert all(sc.start_dist_min <= dist <= sc.start_dist_max + 1e-9
                   for _, allowed, dist, _ in arrivals if not allowed)
    # Drawn at a distance instead, hardly any vehicle meets another exactly.
    drawn = [o for o, _, _, _ in _arrivals(scenario, arrival="distance") if o is not None]
    assert sum(abs(o) < 1e-9 for o in drawn) <= 0.05 * len(drawn)


def test_arrival_offsets_are_uniform_within_the_jitter():
    jitter = 0.8
    offsets = np.array([o for scenario in ("case1", "case2")
                        for o, allowed, _, shared in _arrivals(scenario, meet_jitter=jitter)
                        if allowed and not shared])
    inside = offsets[np.abs(offsets) <= jitter + 1e-9]
    assert inside.size >= 0.8 * offsets.size
    # Uniform on [-jitter, jitter]: mean 0, standard deviation jitter / sqrt(3), quartiles
    # at -+ jitter / 2 (the nearest meeting is not always the one drawn, so loosely).
    assert abs(inside.mean()) < 0.1 * jitter
    assert inside.std() == pytest.approx(jitter / np.sqrt(3), rel=0.15)
    assert np.quantile(inside, [0.25, 0.75]) == pytest.approx([-jitter / 2, jitter / 2],
                                                               abs=0.15 * jitter)


def testmeeting_arrival_respects_the_horizon_and_the_nearest_start():
    params = make_params("case2", meet_jitter=0.0, meet_horizon=6.0)
    sc, geo = params.scenario, params.geometry
    st = initial_state(params, generator(1, WORLD))
    v = int(np.flatnonzero(st.i[I_STAGE] == ENTRY_LINE)[0])
    speed = float(st.f[F_V, v])
    visits = [RingVisit(lane, 0.0, 1e4, t0, 5.0) for lane in (0, 1)
              for t0 in np.arange(-30.0, 10.0, 2.5)]
    draws = {meeting_arrival(st, v, geo, visits, np.random.default_rng(k), sc)
             for k in range(300)}
    meetings = _meetings(st, v, geo, visits)
    allowed = {m for m in meetings if sc.start_dist_min / speed <= m <= sc.meet_horizon}
    assert len(allowed) >= 2 and len(meetings) > len(allowed)
    assert draws == allowed
    assert meeting_arrival(st, v, geo, [], np.random.default_rng(0), sc) is None


def test_met_arrivals_collide_blind_cavs_more_often():
    """Timed to meet, blind CAVs at constant speed collide more than drawn at a distance."""
    def hits(arrival: str) -> int:
        return sum(run_episode("case1", planners.make("blind-constant"), seed, arrival=arrival,
                               meet_jitter=0.0, noise_model="none").metrics["cav_collision"]
                   for seed in range(20))

    assert hits("meet") >= hits("distance") + 4


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"arrival": "poisson"}, "arrival"),
    ({"cav_on_ring": 5}, "cav_on_ring"),
    ({"cav_on_ring": -1}, "cav_on_ring"),
    ({"cav_on_ring": True}, "cav_on_ring"),
    ({"meet_jitter": -0.1}, "meet_jitter"),
    ({"meet_horizon": 0.0}, "meet_horizon"),
])
def test_arrival_fields_validated(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_params("case1", **kwargs)


def test_the_other_fixed_presets_start_everyone_at_a_distance():
    for scenario in ("penetration", "single", "hdv_only"):
        sc = make_params(scenario).scenario
        assert sc.arrival == "distance" and sc.cav_on_ring == 0
        for seed in range(20):
            st = _state(scenario, seed)
            entering = st.i[I_STAGE] == ENTRY_LINE
            assert np.all(st.i[I_STATUS] == ACTIVE)
            assert Counter(st.i[I_STAGE]) == {ENTRY_LINE: entering.sum(),
                                              RING: sc.hdv_on_ring}
