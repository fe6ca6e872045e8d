"""Named scenario presets and the initial world they draw from a seed.

Presets (override any :class:`~roundabout_env.config.ScenarioConfig` field by keyword):

* ``case1``: 4 CAVs (paper Case 1, ROP 100%), two circulating at ``t = 0`` and two entering
  from distinct arms, timed to meet circulating vehicles (``arrival = "meet"``, below).
* ``case2``: 4 CAVs, one per arm, and 4 HDVs, two of them circulating at ``t = 0`` (Case 2,
  ROP 50%); the six entering vehicles are timed to meet circulating ones.
* ``penetration``: any ``n_cav`` / ``n_hdv`` (default 2 / 4), vehicles spread over the arms.
* ``hdv_only``: 8 HDVs and no CAV (runs through the core; the PettingZoo env refuses it).
* ``single``: 1 CAV and 4 HDVs, for the single-agent Gymnasium env.
* ``demand``: Poisson arrivals of HDVs per arm at ``flow`` veh/h, plus a fixed number of CAVs
  (``round(cav_share * 4 * flow * demand_duration / 3600)``) at uniformly random times and
  arms: a Poisson process conditioned on its count, so the agent set is known up front.
* ``capacity``: HDVs only, for entry capacity (``roundabout_bench.experiments``): both entry
  lanes of each of ``saturated_arms`` kept saturated (:func:`refill_saturated`, called
  before every step, puts a vehicle at the start of each such lane that has none waiting),
  and ``conflict_flow`` veh/h of Poisson arrivals on the arm upstream of a single
  saturated arm, driving straight on or left so that all of them pass in front of it.

Arrivals of the fixed-count presets (``arrival``): with ``"distance"`` every entering
vehicle is on its entry lane at ``t = 0``, ``start_dist_min`` to ``start_dist_max`` before
the yield line. With ``"meet"``, as at a busy roundabout, entering vehicles arrive when
somebody is circulating: the circulating vehicles are placed first, then each entering
vehicle in turn is timed so that, at its start speed, it reaches a conflict point of its
entry (where its entry arc crosses the outer ring lane or merges into its own) when a
vehicle already placed (circulating at ``t = 0``, or an earlier entering one once on the
ring) passes that point at its own start speed: one such meeting, with a yield-line arrival
between ``start_dist_min / speed`` and ``meet_horizon``, is drawn uniformly, offset by a
uniform draw in ``+- meet_jitter``. The start distance is then ``speed * arrival`` (at least
``start_dist_min``); an HDV whose start lies beyond the entry lane enters at the lane start
later (``WAITING`` with that spawn time), while a CAV is only timed for meetings it can
reach from its entry lane, so that every agent is in the world from ``t = 0``. A vehicle
with no meeting in its window (nobody passes its conflict points, or only too early or too
late) starts at a drawn distance as with ``"distance"``; one within ``start_spacing`` of a
vehicle of its lane starts that far behind the last one.
The meetings are predictions at constant speed: drivers and planners that brake or
accelerate can avoid them, blind CAVs mostly cannot.

Routes: the turn (1 right, 2 straight, 3 left, 4 U-turn; the exit arm is ``entry + turn``
counter-clockwise) is drawn with ``u_turn_prob`` for the U-turn and equal shares for the
rest. Turns 1 and 2 use the right entry lane and the outer ring lane, turns 3 and 4 the left
entry lane and the inner ring lane; a share ``exit_lane_change_prob`` of inner-lane HDVs plan
to move to the outer lane before leaving. Every random choice comes from the generator.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from roundabout_env.config import Params, ScenarioConfig, apply_overrides
from roundabout_env.dynamics import spawn_waiting, update_pose
from roundabout_env.geometry import (
    CF_IS_EXIT,
    CF_MAJOR_S,
    CF_MAJOR_SEG,
    CF_MINOR_S,
    CF_MINOR_SEG,
    ENTRY_ARC,
    ENTRY_LINE,
    N_ARMS,
    RING,
    SEG_LEN,
    TWO_PI,
    Geometry,
    seg_id,
)
from roundabout_env.routes import ring_exit_arc_length
from roundabout_env.state import (
    ACTIVE,
    EXITED,
    F_CRIT_GAP,
    F_EXIT_TIME,
    F_HEADWAY,
    F_REACTION,
    F_RING_EXIT_S,
    F_S,
    F_SPAWN_TIME,
    F_V,
    F_V0,
    I_AGENT,
    I_ARM_IN,
    I_ARM_OUT,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_PARTNER,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    TRAIT_CARELESS_LC,
    TRAIT_FORCED_ENTRY,
    TRAIT_SKIP_EXIT_LC,
    WAITING,
    WorldState,
)

PRESETS: dict[str, dict[str, Any]] = {
    "case1": {"n_cav": 4, "n_hdv": 0, "cav_on_ring": 2, "arrival": "meet"},
    "case2": {"n_cav": 4, "n_hdv": 4, "hdv_on_ring": 2, "arrival": "meet"},
    "penetration": {"n_cav": 2, "n_hdv": 4, "hdv_on_ring": 1},
    "hdv_only": {"n_cav": 0, "n_hdv": 8, "hdv_on_ring": 2},
    "single": {"n_cav": 1, "n_hdv": 4, "hdv_on_ring": 2},
    "demand": {"flow": 300.0, "cav_share": 0.25, "demand_duration": 120.0,
               "time_limit": 180.0, "start_speed_min": 4.0},
    "capacity": {"n_cav": 0, "n_hdv": 0, "hdv_on_ring": 0, "saturated_arms": (0,),
                 "conflict_flow": 600.0, "time_limit": 1020.0, "start_speed_min": 4.0},
}


def make_params(scenario: str = "case2", **overrides: Any) -> Params:
    """Parameters of a named preset with flat keyword overrides.

    Raises:
        ValueError: unknown scenario name, unknown override key or invalid value.
    """
    if scenario not in PRESETS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {sorted(PRESETS)}")
    base = Params(scenario=ScenarioConfig(name=scenario, **PRESETS[scenario]))
    return apply_overrides(base, overrides)


def n_agents(params: Params) -> int:
    """Number of CAVs (agents) the scenario creates, known before any seed is drawn."""
    sc = params.scenario
    if sc.flow > 0:
        return round(sc.cav_share * N_ARMS * sc.flow * sc.demand_duration / 3600.0)
    return sc.n_cav


def turn_shares(sc: ScenarioConfig) -> np.ndarray:
    """``[4]`` probabilities of the turns 1 (right) .. 4 (U-turn) of a new vehicle [-]."""
    p_other = (1.0 - sc.u_turn_prob) / 3.0
    return np.array([p_other, p_other, p_other, sc.u_turn_prob])


def draw_route(rng: np.random.Generator, sc: ScenarioConfig) -> int:
    """A new vehicle's turn (1 .. 4), drawn with :func:`turn_shares`."""
    return int(rng.choice(4, p=turn_shares(sc))) + 1


def _draw_lane_turn(rng: np.random.Generator, sc: ScenarioConfig, lane: int) -> int:
    """A turn that uses entry lane ``lane``, with the shares of :func:`draw_route`."""
    p_other = (1.0 - sc.u_turn_prob) / 3.0
    if lane == 1:
        return int(rng.integers(1, 3))
    return 4 if rng.random() < sc.u_turn_prob / (sc.u_turn_prob + p_other) else 3


def set_route(st: WorldState, v: int, arm: int, turn: int, is_cav: bool,
               rng: np.random.Generator, params: Params) -> None:
    """Give slot ``v`` of ``st`` its route and, for an HDV, a driver drawn from ``HdvConfig``.

    Args:
        st: world state written in place.
        v: vehicle slot.
        arm: entry arm.
        turn: 1 (right) .. 4 (U-turn); the exit arm is ``arm + turn`` counter-clockwise.
        is_cav: a CAV (desired speed ``v_des``, no driver draw) or an HDV.
        rng: generator of the draws.
        params: world parameters.
    """
    lane = 1 if turn <= 2 else 0
    plan = lane
    if not is_cav and lane == 0 and rng.random() < params.hdv.exit_lane_change_prob:
        plan = 1
    st.i[I_ARM_IN, v] = arm
    st.i[I_ARM_OUT, v] = (arm + turn) % N_ARMS
    st.i[I_LANE, v] = lane
    st.i[I_PLAN_LANE, v] = plan
    st.i[I_IS_CAV, v] = int(is_cav)
    h = params.hdv
    st.f[F_V0, v] = params.dynamics.v_des if is_cav else h.v0_mean * (
        1.0 + rng.uniform(-h.v0_spread, h.v0_spread))
    st.f[F_CRIT_GAP, v] = rng.uniform(h.crit_gap_min, h.crit_gap_max)
    st.f[F_HEADWAY, v] = h.time_headway
    if not is_cav:
        _draw_driver(st, v, rng, params)


def _draw_driver(st: WorldState, v: int, rng: np.random.Generator, params: Params) -> None:
    """Draw the type, reaction time and failure modes of HDV ``v``'s driver.

    The type scales the desired speed and the time headway and shifts the critical gap
    already drawn; a lane plan to the outer lane must already be set for the skipped exit
    lane change to apply.
    """
    h = params.hdv
    kind = int(rng.choice(3, p=h.type_shares))
    st.i[I_DRIVER_TYPE, v] = kind
    st.f[F_V0, v] *= h.type_v0_factor[kind]
    st.f[F_HEADWAY, v] = h.time_headway * h.type_headway_factor[kind]
    st.f[F_CRIT_GAP, v] += h.type_crit_gap_shift[kind]
    st.f[F_REACTION, v] = rng.uniform(h.reaction_time_min, h.reaction_time_max) \
        + h.reaction_delay
    u = rng.random(3)
    traits = 0
    if u[0] < h.forced_entry_share:
        traits |= TRAIT_FORCED_ENTRY
    if u[1] < h.careless_lc_share:
        traits |= TRAIT_CARELESS_LC
    if st.i[I_PLAN_LANE, v] != st.i[I_LANE, v] and u[2] < h.skip_exit_lc_share:
        traits |= TRAIT_SKIP_EXIT_LC
    st.i[I_TRAITS, v] = traits


def _place_on_entry(st: WorldState, v: int, geo: Geometry, dist: float) -> None:
    sid = seg_id(ENTRY_LINE, int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v]))
    st.i[I_STAGE, v] = ENTRY_LINE
    st.f[F_S, v] = geo.seg[sid, SEG_LEN] - dist


def _place_on_ring(st: WorldState, v: int, geo: Geometry, rng: np.random.Generator,
                   taken: list[tuple[int, float]], spacing: float) -> None:
    """Put a circulating vehicle at a free spot of its lane.

    The spot is at least ``spacing`` from the others in that lane; the entry arm becomes the
    last one upstream of it, and the exit arm is kept if at least 45 degrees ahead, else moved
    one arm on.
    """
    lane = int(st.i[I_LANE, v])
    radius = geo.ring_radius[lane]
    for _ in range(1000):
        theta = rng.uniform(0.0, TWO_PI)
        if all(other != lane or abs((theta - th + math.pi) % TWO_PI - math.pi) * radius
               >= spacing for other, th in taken):
            break
    else:
        raise ValueError(f"no free spot on ring lane {lane} for vehicle {v}: reduce "
                         "hdv_on_ring or start_spacing")
    taken.append((lane, theta))
    upstream = (theta - geo.merge_theta[:, lane]) % TWO_PI
    st.i[I_ARM_IN, v] = int(np.argmin(upstream))
    arm_out = int(st.i[I_ARM_OUT, v])
    if (geo.diverge_theta[arm_out, lane] - theta) % TWO_PI < math.pi / 4:
        st.i[I_ARM_OUT, v] = (arm_out + 1) % N_ARMS
    st.i[I_STAGE, v] = RING
    st.f[F_S, v] = radius * theta
    st.f[F_RING_EXIT_S, v] = ring_exit_arc_length(
        theta, radius, geo.diverge_theta[st.i[I_ARM_OUT, v], lane])


class RingVisit(NamedTuple):
    """A vehicle's predicted pass along its ring lane, at its start speed.

    Attributes:
        lane: ring lane (0 inner, 1 outer).
        s_in: ring arc length where it is at ``t_in``, in ``[0, circumference)`` [m].
        s_out: unwrapped ring arc length where it leaves the ring (``>= s_in``) [m].
        t_in: time it is at ``s_in`` [s].
        speed: its start speed, held in the prediction [m/s].
    """

    lane: int
    s_in: float
    s_out: float
    t_in: float
    speed: float

    def pass_time(self, lane: int, s: float, circumference: float) -> float | None:
        """Time it passes arc length ``s`` of ring lane ``lane`` [s]; ``None`` if it does not."""
        if lane != self.lane:
            return None
        ds = (s - self.s_in) % circumference
        if self.s_in + ds > self.s_out:
            return None
        return self.t_in + ds / self.speed


def entry_visit(st: WorldState, v: int, geo: Geometry, t_yield: float) -> RingVisit:
    """The ring pass of entering vehicle ``v`` that reaches its yield line at ``t_yield``."""
    arm, lane = int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v])
    speed = float(st.f[F_V, v])
    theta = float(geo.merge_theta[arm, lane])
    radius = float(geo.ring_radius[lane])
    s_out = ring_exit_arc_length(theta, radius,
                                 float(geo.diverge_theta[st.i[I_ARM_OUT, v], lane]))
    arc = geo.seg[seg_id(ENTRY_ARC, arm, lane), SEG_LEN]
    return RingVisit(lane, radius * theta, s_out, t_yield + arc / speed, speed)


def meeting_arrival(st: WorldState, v: int, geo: Geometry, visits: list[RingVisit],
                     rng: np.random.Generator, sc: ScenarioConfig) -> float | None:
    """A yield-line arrival time of entering vehicle ``v`` that meets a circulating vehicle.

    Every pass of a vehicle in ``visits`` over a conflict point of ``v``'s entry arc (the
    crossing of the outer lane from the left entry lane, the merge into its own ring lane)
    gives the time ``v`` reaches its yield line, at its start speed, if it is to be at that
    point at the same moment. One of those times between ``start_dist_min / speed`` and
    ``meet_horizon`` is chosen uniformly, plus a uniform offset in ``+- meet_jitter``. A CAV's
    window ends ``meet_jitter`` before it would have to start beyond its entry lane, so that
    every agent is in the world from ``t = 0`` (what ``baselines.core_world.CoreWorld`` simulates).

    Returns:
        The arrival time [s], or ``None`` if no pass can be met.
    """
    speed = float(st.f[F_V, v])
    arm, lane = int(st.i[I_ARM_IN, v]), int(st.i[I_LANE, v])
    arc_sid = seg_id(ENTRY_ARC, arm, lane)
    cf = geo.conflicts
    rows = cf[(cf[:, CF_MINOR_SEG] == arc_sid) & (cf[:, CF_IS_EXIT] == 0)]
    earliest = sc.start_dist_min / speed
    latest = sc.meet_horizon
    if st.i[I_IS_CAV, v]:
        length = geo.seg[seg_id(ENTRY_LINE, arm, lane), SEG_LEN]
        latest = min(latest, length / speed - sc.meet_jitter)
    times = []
    for row in rows:
        ring_lane = int(row[CF_MAJOR_SEG])
        circumference = geo.seg[seg_id(RING, 0, ring_lane), SEG_LEN]
        for visit in visits:
            t = visit.pass_time(ring_lane, float(row[CF_MAJOR_S]), circumference)
            if t is None:
                continue
            arrival = t - row[CF_MINOR_S] / speed
            if earliest <= arrival <= latest:
                times.append(arrival)
    if not times:
        return None
    return times[int(rng.integers(len(times)))] + rng.uniform(-sc.meet_jitter, sc.meet_jitter)


def initial_state(params: Params, rng: np.random.Generator) -> WorldState:
    """Draw the initial world of a scenario.

    Args:
        params: world parameters; ``params.scenario`` says who is on the road.
        rng: the episode's generator.

    Returns:
        The state at ``t = 0``; CAV slots carry agent indices ``0 ... n_agents - 1``.
    """
    sc = params.scenario
    geo = params.geometry
    if sc.saturated_arms:
        st = _capacity_state(params, rng, geo)
    elif sc.flow > 0:
        st = _demand_state(params, rng, geo)
    else:
        st = _fixed_state(params, rng, geo)
    for v in range(st.n):
        update_pose(st.f, st.i, geo.seg, v)
    spawn_waiting(st.f, st.i, geo.seg, params.kernel, 0.0)
    return st


def _fixed_state(params: Params, rng: np.random.Generator, geo: Geometry) -> WorldState:
    sc = params.scenario
    n = sc.n_cav + sc.n_hdv
    st = WorldState.empty(n)
    is_cav = [True] * sc.n_cav + [False] * sc.n_hdv
    on_ring = ([True] * sc.cav_on_ring + [False] * (n - sc.cav_on_ring - sc.hdv_on_ring)
               + [True] * sc.hdv_on_ring)
    order = list(range(n))
    if sc.arrival == "meet":
        # Circulating vehicles first, so that the entering ones can be timed to meet them.
        order = [v for v in order if on_ring[v]] + [v for v in order if not on_ring[v]]
    # CAVs take the arms in a random order, one per arm first; entry HDVs follow.
    arms = [int(a) for a in rng.permutation(N_ARMS)]
    lane_dists: dict[tuple[int, int], list[float]] = {}
    ring_taken: list[tuple[int, float]] = []
    visits: list[RingVisit] = []
    n_entry = 0
    for v in order:
        arm = arms[n_entry % N_ARMS] if not on_ring[v] else int(rng.integers(N_ARMS))
        set_route(st, v, arm, draw_route(rng, sc), is_cav[v], rng, params)
        speed = rng.uniform(sc.start_speed_min, sc.start_speed_max)
        st.f[F_V, v] = speed
        st.i[I_STATUS, v] = ACTIVE
        if on_ring[v]:
            _place_on_ring(st, v, geo, rng, ring_taken, sc.start_spacing)
            lane = int(st.i[I_LANE, v])
            visits.append(RingVisit(lane, float(st.f[F_S, v]), float(st.f[F_RING_EXIT_S, v]),
                                    0.0, speed))
            continue
        n_entry += 1
        lane = int(st.i[I_LANE, v])
        key = (arm, lane)
        arrival = meeting_arrival(st, v, geo, visits, rng, sc) if sc.arrival == "meet" \
            else None
        if arrival is None:
            dist = rng.uniform(sc.start_dist_min, sc.start_dist_max)
        else:
            dist = max(sc.start_dist_min, speed * arrival)
        taken = lane_dists.setdefault(key, [])
        if any(abs(dist - d) < sc.start_spacing for d in taken):
            dist = max(taken) + sc.start_spacing
        length = geo.seg[seg_id(ENTRY_LINE, arm, lane), SEG_LEN]
        if dist > length:
            # Not on the map yet: it enters at the lane start when it would have reached it.
            st.f[F_SPAWN_TIME, v] = (dist - length) / speed
            st.i[I_STATUS, v] = WAITING
            _place_on_entry(st, v, geo, length)
        else:
            taken.append(dist)
            _place_on_entry(st, v, geo, dist)
        visits.append(entry_visit(st, v, geo, dist / speed))
    st.i[I_AGENT, :sc.n_cav] = np.arange(sc.n_cav)
    return st


def _demand_state(params: Params, rng: np.random.Generator, geo: Geometry) -> WorldState:
    sc = params.scenario
    n_cav = n_agents(params)
    rate = sc.flow * (1.0 - sc.cav_share) * sc.demand_duration / 3600.0
    hdv_arms = np.concatenate([np.full(rng.poisson(rate), k) for k in range(N_ARMS)])
    arms = np.concatenate([rng.integers(0, N_ARMS, n_cav), hdv_arms]).astype(int)
    times = rng.uniform(0.0, sc.demand_duration, arms.size)
    is_cav = np.arange(arms.size) < n_cav
    # The first CAV arrives at t = 0, so an episode never opens with no agent.
    if n_cav:
        times[0] = 0.0
    order = np.lexsort((np.arange(arms.size), times))
    st = WorldState.empty(arms.size)
    agent = 0
    for v, src in enumerate(order):
        set_route(st, v, int(arms[src]), draw_route(rng, sc), bool(is_cav[src]), rng, params)
        st.f[F_V, v] = rng.uniform(sc.start_speed_min, sc.start_speed_max)
        st.f[F_SPAWN_TIME, v] = times[src]
        st.i[I_STATUS, v] = WAITING
        _place_on_entry(st, v, geo, geo.seg[seg_id(ENTRY_LINE, int(arms[src]),
                                                   int(st.i[I_LANE, v])), SEG_LEN])
        if is_cav[src]:
            st.i[I_AGENT, v] = agent
            agent += 1
    return st


SATURATED_POOL = 24
"""Vehicle slots per saturated entry lane that :func:`refill_saturated` recycles [-]."""


def _capacity_state(params: Params, rng: np.random.Generator, geo: Geometry) -> WorldState:
    """Spare slots for the saturated lanes, then the Poisson arrivals of the conflicting arm.

    Every slot starts as an exited vehicle (status ``EXITED``, exit time 0) except the
    arrivals, which wait for their time; :func:`refill_saturated` fills the saturated lanes.
    """
    sc = params.scenario
    n_pool = SATURATED_POOL * 2 * len(sc.saturated_arms)
    n_conf = int(rng.poisson(sc.conflict_flow * sc.time_limit / 3600.0))
    st = WorldState.empty(n_pool + n_conf)
    st.i[I_STATUS, :n_pool] = EXITED
    st.f[F_EXIT_TIME, :n_pool] = 0.0
    if n_conf:
        arm = (sc.saturated_arms[0] - 1) % N_ARMS
        times = np.sort(rng.uniform(0.0, sc.time_limit, n_conf))
        for v, t in zip(range(n_pool, n_pool + n_conf), times, strict=True):
            set_route(st, v, arm, int(rng.integers(2, 4)), False, rng, params)
            st.f[F_V, v] = rng.uniform(sc.start_speed_min, sc.start_speed_max)
            st.f[F_SPAWN_TIME, v] = t
            st.i[I_STATUS, v] = WAITING
            _place_on_entry(st, v, geo, geo.seg[seg_id(ENTRY_LINE, arm, int(st.i[I_LANE, v])),
                                                SEG_LEN])
    refill_saturated(st, params, rng)
    return st


def refill_saturated(st: WorldState, params: Params, rng: np.random.Generator) -> None:
    """Keep a vehicle waiting at the start of every entry lane of ``saturated_arms``.

    For each such lane without a waiting vehicle, a slot that is no longer in the world
    (exited, collided or off-road) becomes a new HDV with a route for that lane, waiting at
    the lane start from ``st.t`` on; the step lets it in once the start is free (the
    ``start_spacing`` rule of ``dynamics.spawn_waiting``). Does nothing for other scenarios,
    and skips a lane when no slot is free.

    Args:
        st: the world, modified in place.
        params: world parameters.
        rng: the episode's generator (routes, driver parameters, start speed).
    """
    sc = params.scenario
    if not sc.saturated_arms:
        return
    geo = params.geometry
    status = st.i[I_STATUS]
    waiting = status == WAITING
    free = np.flatnonzero((status != WAITING) & (status != ACTIVE))
    k = 0
    for arm in sc.saturated_arms:
        for lane in (0, 1):
            if np.any(waiting & (st.i[I_ARM_IN] == arm) & (st.i[I_LANE] == lane)):
                continue
            if k == free.size:
                return
            v = int(free[k])
            k += 1
            st.f[:, v] = 0.0
            st.i[:, v] = 0
            st.f[F_EXIT_TIME, v] = -1.0
            st.i[I_PARTNER, v] = -1
            st.i[I_AGENT, v] = -1
            set_route(st, v, arm, _draw_lane_turn(rng, sc, lane), False, rng, params)
            st.f[F_V, v] = rng.uniform(sc.start_speed_min, sc.start_speed_max)
            st.f[F_SPAWN_TIME, v] = st.t
            st.i[I_STATUS, v] = WAITING
            _place_on_entry(st, v, geo, geo.seg[seg_id(ENTRY_LINE, arm, lane), SEG_LEN])
            update_pose(st.f, st.i, geo.seg, v)
