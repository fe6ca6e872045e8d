"""Human driver model: IDM car following, gap acceptance, lane keeping, lane plan, noise.

This is the only implementation of the HDV model; the simulator, the IDM baseline and the
planners' predictions all call it.

* Longitudinal: IDM (Treiber et al. 2000) on the nearest of (a) the vehicle ahead along the
  route (including cars just off or onto an exit arc that still overlap the ring lane),
  (b) vehicles of the other stream at a conflict point ahead, projected onto this
  vehicle's path at the same distance to the point ("virtual vehicles"), and (c) a stop
  line at the yield point while the gap is refused.
* Gap acceptance: before its yield point (the end of the entry lane, or the diverge point of
  an exit that crosses the outer lane) a driver checks each vehicle of the priority stream
  that will reach the conflict point: the gap is accepted if that vehicle's headway is at
  least the driver's critical gap and it arrives no sooner than a margin after the driver,
  at its maximum acceleration (``entry_accel`` entering, :func:`max_accel`), would have
  cleared the point, or if it will have cleared the point before the driver gets there
  (:func:`gap_accepted`); an entering driver also keeps clear of a queued ring
  (:func:`room_to_clear`). The driver commits once it accepts and could no longer stop
  comfortably, or on passing the yield point.
* Priority with committed vehicles: one rule both drivers evaluate (:func:`keeps_priority`):
  a circulating driver who would arrive before the committed car has cleared and cannot
  stop behind it at ``yield_decel_max`` keeps priority and the committed driver stops
  short of the conflict (``CF_START``) if it can; otherwise whoever is nearer the point
  goes first (CAVs included as either party).
* Driver types and failure modes: each HDV's desired speed, time headway (``F_HEADWAY``),
  critical gap and reaction time (``F_REACTION``) are its own (drawn by type,
  ``scenarios._draw_driver``). A circulating driver reacts to a committed vehicle across
  its path only once that vehicle has been committed for the driver's reaction time
  (``F_COMMIT_AGE``). Failure modes are bits of ``I_TRAITS`` (:func:`gap_accepted`;
  careless lane changes: ``dynamics.lane_change_allowed_within``).
* Lateral: a lane keeper steers the relative heading ``phi`` so that the lateral offset
  decays with time constant ``lk_lateral_time``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from roundabout_env.geometry import (
    CF_CLEAR,
    CF_IS_EXIT,
    CF_KIND,
    CF_LEAD_IN,
    CF_MAJOR_S,
    CF_MAJOR_SEG,
    CF_MINOR_S,
    CF_START,
    ENTRY_ARC,
    ENTRY_LINE,
    EXIT_ARC,
    RING,
    SEG_LEN,
    TWO_PI,
    arc_conflict_rows,
    mod_positive,
    seg_of,
    wrap_pi,
)
from roundabout_env.kernel_params import (
    P_BRAKE_MAX,
    P_ENTRY_ACCEL,
    P_EXIT_GAIN,
    P_EXIT_GAP_FACTOR,
    P_EXIT_SIGMA,
    P_FORCED_GAP,
    P_GAP_CLEAR_MARGIN,
    P_IDM_A,
    P_IDM_B,
    P_IDM_DELTA,
    P_IDM_S0,
    P_LEN,
    P_LK_FULLV,
    P_LK_MAXH,
    P_LK_THEAD,
    P_LK_TLAT,
    P_LOOK_AHEAD,
    P_MULT_PHI_IN,
    P_MULT_PHI_OUT,
    P_MULT_V_IN,
    P_MULT_V_OUT,
    P_PHIDOT_MAX,
    P_WID,
    P_YIELD_DECEL,
)
from roundabout_env.routes import (
    PC_CUM,
    PC_S0,
    PC_S1,
    PC_SEG,
    path_distance,
    piece_distance,
    ring_exit_arc_length,
)
from roundabout_env.state import (
    ACTIVE,
    F_COMMIT_AGE,
    F_CRIT_GAP,
    F_HEADWAY,
    F_PHI,
    F_PSI,
    F_REACTION,
    F_RING_EXIT_S,
    F_S,
    F_V,
    F_V0,
    F_X,
    F_Y,
    I_ARM_IN,
    I_ARM_OUT,
    I_COMMITTED,
    I_LANE,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    TRAIT_FORCED_ENTRY,
    TRAIT_SKIP_EXIT_LC,
)

FAR = 1.0e6  # gap used when nothing is ahead [m]
LC_WINDOW_MIN = 12.0  # closest distance to the exit at which a planned lane change starts [m]
LC_WINDOW_MAX = 60.0  # farthest distance to the exit at which it starts [m]
DIVERGE_OVERLAP = 6.5  # exit arcs overlap the lane this far past a diverge point; ring cars
# up to it plus a length (centre) past it are in the way of a car leaving there [m]
STOP_MARGIN = 0.5  # room a yielding driver keeps to the vehicle it stops for [m]
OVERLAP_MARGIN = 0.3  # side clearance below which a car of the other lane is in this one [m]


@njit(cache=True, inline="always")
def idm_accel(v: float, v0: float, headway: float, gap: float, v_lead: float, a: float,
              kp: np.ndarray) -> float:
    """IDM acceleration, not yet clipped to the braking limit [m/s^2].

    Args:
        v: own speed [m/s].
        v0: desired speed [m/s].
        headway: safe time headway ``T`` [s].
        gap: bumper-to-bumper gap to the leader (``FAR`` for none) [m].
        v_lead: leader speed [m/s].
        a: maximum acceleration ``a`` (``idm_accel``, or ``entry_accel`` for a driver
            entering through an accepted gap, :func:`max_accel`) [m/s^2].
        kp: kernel parameters.
    """
    free = 1.0 - (v / v0) ** kp[P_IDM_DELTA]
    if gap >= FAR:
        return a * free
    s_star = kp[P_IDM_S0] + max(0.0, v * headway + v * (v - v_lead) /
                                (2.0 * math.sqrt(a * kp[P_IDM_B])))
    g = max(gap, 0.1)
    return a * (free - (s_star / g) ** 2)


@njit(cache=True, inline="always")
def max_accel(ins: np.ndarray, kp: np.ndarray, v: int) -> float:
    """The driver's maximum acceleration [m/s^2].

    ``entry_accel`` from committing to an entry gap until it is on the ring, else the IDM
    ``idm_accel``.
    """
    stage = ins[I_STAGE, v]
    if stage == ENTRY_ARC or (stage == ENTRY_LINE and ins[I_COMMITTED, v] == 1):
        return kp[P_ENTRY_ACCEL]
    return kp[P_IDM_A]


@njit(cache=True, inline="always")
def lane_keeper(e: float, phi: float, v: float, kp: np.ndarray) -> float:
    """Relative heading rate that steers the lateral offset ``e`` towards 0 [rad/s].

    The desired heading makes ``de/dt = v sin(phi) = -e / lk_lateral_time``, capped at
    ``lk_max_heading``; the rate closes the heading error with time constant
    ``lk_heading_time`` and is scaled down linearly below ``lk_full_speed`` (a car that
    hardly rolls hardly turns).
    """
    target = -e / (kp[P_LK_TLAT] * max(v, 0.5))
    target = max(-1.0, min(1.0, target))
    phi_des = math.asin(target)
    phi_des = max(-kp[P_LK_MAXH], min(kp[P_LK_MAXH], phi_des))
    rate = (phi_des - phi) / kp[P_LK_THEAD]
    lim = kp[P_PHIDOT_MAX] * min(1.0, v / kp[P_LK_FULLV])
    return max(-lim, min(lim, rate))


@njit(cache=True)
def exit_proximity(theta: float, sigma: float) -> float:
    """``sum_k exp(-dtheta_k^2 / (2 sigma^2))`` over the four exits (the arm axes) [-].

    The exit term of ``M_exit``; shared by the simulated HDV noise and the predicted HDV
    covariance (``safety/prediction.py``).

    Args:
        theta: polar angle of the position [rad].
        sigma: angular range ``sigma_exit`` [rad].
    """
    acc = 0.0
    two_s2 = 2.0 * sigma * sigma
    for k in range(4):
        d = mod_positive(theta - k * 0.5 * math.pi + math.pi, TWO_PI) - math.pi
        acc += math.exp(-d * d / two_s2)
    return acc


@njit(cache=True)
def noise_scales(lane: int, x: float, y: float, kp: np.ndarray) -> tuple[float, float]:
    """Lane-specific, exit-amplified noise scales ``(accel [m/s^2], yaw rate [rad/s])``.

    Returns the multipliers only; callers multiply by ``sigma_accel`` / ``sigma_yaw`` and a
    standard normal draw. ``M_exit = 1 + xi sum_k exp(-dtheta_k^2 / (2 sigma_exit^2))`` over
    the four arm angles.
    """
    amp = 1.0 + kp[P_EXIT_GAIN] * exit_proximity(math.atan2(y, x), kp[P_EXIT_SIGMA])
    if lane == 0:
        return kp[P_MULT_V_IN] * amp, kp[P_MULT_PHI_IN] * amp
    return kp[P_MULT_V_OUT] * amp, kp[P_MULT_PHI_OUT] * amp


@njit(cache=True)
def stream_distances(fs: np.ndarray, ins: np.ndarray, conflicts: np.ndarray,
                     ring_radius: np.ndarray, pieces: np.ndarray, npieces: np.ndarray,
                     d_major: np.ndarray, d_minor: np.ndarray) -> None:
    """Fill ``d_major, d_minor [C, V]``: each vehicle's distance to each conflict point.

    A vehicle is in the minor stream of a conflict if its path runs through the point on
    the arc; otherwise in the major stream if its path runs through it on the ring lane;
    ``nan`` where neither. Negative values mean "passed by that much" (own segment only).
    Same result as :func:`routes.path_distance` per pair, in one pass over the pieces.
    """
    n_c = conflicts.shape[0]
    d_major[:, :] = math.nan
    d_minor[:, :] = math.nan
    for v in range(fs.shape[1]):
        if ins[I_STATUS, v] != ACTIVE:
            continue
        own = pieces[v]  # one view per vehicle, not one per call
        # Minor (arc) points first: a point on a vehicle's arc makes it minor there.
        for p in range(npieces[v]):
            sid = int(own[p, PC_SEG])
            first, second = arc_conflict_rows(sid)
            for c in (first, second):
                if c >= 0:
                    d_minor[c, v] = piece_distance(own, p, sid, conflicts[c, CF_MINOR_S],
                                                   ring_radius, 0.0)
        for p in range(npieces[v]):
            sid = int(pieces[v, p, PC_SEG])
            if sid >= 2:
                continue
            # Ring points are matched modulo the circumference: reduce the piece start once.
            circ = TWO_PI * ring_radius[sid]
            s0 = pieces[v, p, PC_S0]
            s0_mod = mod_positive(s0, circ)
            span = pieces[v, p, PC_S1] - s0
            cum = pieces[v, p, PC_CUM]
            for c in range(n_c):
                if int(conflicts[c, CF_MAJOR_SEG]) != sid or not math.isnan(d_minor[c, v]) \
                        or not math.isnan(d_major[c, v]):
                    continue
                ahead = conflicts[c, CF_MAJOR_S] - s0_mod  # both in [0, circ) up to rounding
                if ahead < 0.0:
                    ahead += circ
                if ahead <= span:
                    d_major[c, v] = cum + ahead
                elif p == 0:
                    d_major[c, v] = ahead - circ


@njit(cache=True, inline="always")
def yield_distance(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, v: int) -> float:
    """Centre distance to the vehicle's next yield point, ``nan`` if it has none [m]."""
    if ins[I_COMMITTED, v] == 1:
        return math.nan
    stage = ins[I_STAGE, v]
    if stage == ENTRY_LINE:
        return seg[seg_of(ENTRY_LINE, ins[I_ARM_IN, v], ins[I_LANE, v]), SEG_LEN] - fs[F_S, v]
    if stage == RING and ins[I_LANE, v] == 0:
        return fs[F_RING_EXIT_S, v] - fs[F_S, v]
    return math.nan


@njit(cache=True)
def time_to_cover(dist: float, v: float, accel: float, v0: float) -> float:
    """Time to drive ``dist`` from speed ``v`` accelerating at ``accel`` up to ``v0`` [s]."""
    if dist <= 0.0:
        return 0.0
    if v >= v0:
        return dist / max(v, 1e-6)
    t_acc = (v0 - v) / accel
    d_acc = 0.5 * (v + v0) * t_acc
    if dist <= d_acc:
        return (-v + math.sqrt(v * v + 2.0 * accel * dist)) / accel
    return t_acc + (dist - d_acc) / v0


@njit(cache=True, inline="always")
def zone_length(conflicts: np.ndarray, kp: np.ndarray, c: int) -> float:
    """Centre distance past conflict point ``c`` after which a vehicle has cleared it [m].

    A crossing is cleared once the whole car is out of the other lane's band (``CF_CLEAR``
    plus half a length and 0.5 m); a merge once the car is a length plus the jam gap ahead.
    """
    if conflicts[c, CF_KIND] == 0.0:
        return conflicts[c, CF_CLEAR] + 0.5 * kp[P_LEN] + 0.5
    return kp[P_LEN] + kp[P_IDM_S0]


@njit(cache=True, inline="always")
def gap_accepted(fs: np.ndarray, ins: np.ndarray, conflicts: np.ndarray, kp: np.ndarray,
                 d_major: np.ndarray, d_minor: np.ndarray, v: int) -> bool:
    """Gap acceptance of vehicle ``v`` for every conflict behind its next yield point.

    Against each priority vehicle ``j`` that will reach a conflict point the gap is accepted
    if (a) ``j`` is more than a length before the point, its headway at the entry's
    reference line (the time it needs to get there, HCM's critical-headway reference,
    ``CF_LEAD_IN`` short of the point) is at least the driver's critical headway ``tc``
    (times ``exit_gap_factor`` at an exit, where the reference is the point itself), and it
    reaches the point no sooner than ``gap_clear_margin`` after the driver, accelerating
    from its current speed at ``entry_accel`` (entering) or the IDM ``a`` (exiting), has
    cleared it (:func:`zone_length`); or (b)
    ``j`` will itself have cleared the point before the driver gets there.

    Failure modes (``I_TRAITS``): a driver who forces entries accepts, on entering, any
    priority vehicle ``forced_crit_gap`` or more from the reference line, with no clearing
    margin; one who skips its exit lane change cuts across the outer lane without yielding.
    """
    exiting = ins[I_STAGE, v] == RING
    traits = ins[I_TRAITS, v]
    if exiting and traits & TRAIT_SKIP_EXIT_LC:
        return True
    forced = not exiting and traits & TRAIT_FORCED_ENTRY
    length = kp[P_LEN]
    speed = fs[F_V, v]
    v0 = fs[F_V0, v]
    a = kp[P_IDM_A] if exiting else kp[P_ENTRY_ACCEL]
    tc = fs[F_CRIT_GAP, v] * (kp[P_EXIT_GAP_FACTOR] if exiting else 1.0)
    margin = kp[P_GAP_CLEAR_MARGIN]
    if forced:
        tc = kp[P_FORCED_GAP]
    for c in range(conflicts.shape[0]):
        d_own = d_minor[c, v]
        if math.isnan(d_own) or (conflicts[c, CF_IS_EXIT] == 1.0) != exiting:
            continue
        zone_back = zone_length(conflicts, kp, c)
        lead_in = conflicts[c, CF_LEAD_IN]
        t_own_arrive = time_to_cover(d_own - 0.5 * length, speed, a, v0)
        t_own_clear = time_to_cover(d_own + zone_back, speed, a, v0)
        for j in range(fs.shape[1]):
            dj = d_major[c, j]
            if j == v or math.isnan(dj) or dj < -zone_back:
                continue
            vj = max(fs[F_V, j], 0.1)
            after = dj > length and (dj - lead_in) / vj >= tc and \
                (forced or dj / vj >= t_own_clear + margin)
            before = (dj + zone_back) / vj <= t_own_arrive
            if not (after or before):
                return False
    return True


@njit(cache=True, inline="always")
def room_to_clear(fs: np.ndarray, ins: np.ndarray, conflicts: np.ndarray, kp: np.ndarray,
                  d_minor: np.ndarray, v: int, gap_route: float, v_route: float) -> bool:
    """Whether an entering driver would have room to clear its merge ("keep clear").

    A driver does not enter while the car ahead on its route, moving on at its present
    speed for as long as the driver needs to clear the merge (at ``entry_accel``), would
    still be too near for the driver's rear to get a jam gap past the merge point: it would
    stop in the circulating lane and block it. Exits always have room.

    Args:
        fs: float state.
        ins: integer state.
        conflicts: conflict table.
        kp: kernel parameters.
        d_minor: ``[C, V]`` distances to the conflict points as the yielding stream [m].
        v: the driver.
        gap_route: bumper-to-bumper gap to the car ahead on its route (``FAR``: none) [m].
        v_route: that car's speed [m/s].
    """
    if ins[I_STAGE, v] == RING or gap_route >= FAR:
        return True
    for c in range(conflicts.shape[0]):
        if conflicts[c, CF_KIND] == 1.0 and not math.isnan(d_minor[c, v]):
            t_clear = time_to_cover(d_minor[c, v] + zone_length(conflicts, kp, c), fs[F_V, v],
                                    kp[P_ENTRY_ACCEL], fs[F_V0, v])
            return gap_route + v_route * t_clear >= d_minor[c, v] + 0.5 * kp[P_LEN] + \
                kp[P_IDM_S0]
    return True


@njit(cache=True, inline="always")
def keeps_priority(fs: np.ndarray, ins: np.ndarray, conflicts: np.ndarray, kp: np.ndarray,
                   c: int, major: int, minor: int, d_major: float, d_minor: float) -> bool:
    """Whether a circulating driver keeps priority over a committed yielding-stream vehicle.

    It does when it would reach conflict point ``c`` before the committed vehicle, at its
    maximum acceleration (:func:`max_accel`), has cleared the point plus
    ``gap_clear_margin`` (the clearing test of :func:`gap_accepted`), and it cannot stop
    behind that vehicle's projection: covering the rest of its reaction time at constant
    speed and then braking at ``yield_decel_max`` needs more than the gap less
    ``STOP_MARGIN``. Both drivers evaluate this same rule (:func:`driver_model`), so they
    never both go or both wait.

    Args:
        fs: float state.
        ins: integer state.
        conflicts: conflict table.
        kp: kernel parameters.
        c: conflict point.
        major: the circulating vehicle.
        minor: the committed vehicle.
        d_major: the circulating vehicle's distance to the point [m].
        d_minor: the committed vehicle's distance to the point [m].
    """
    speed = fs[F_V, major]
    t_clear = time_to_cover(d_minor + zone_length(conflicts, kp, c), fs[F_V, minor],
                            max_accel(ins, kp, minor), fs[F_V0, minor])
    if d_major >= (t_clear + kp[P_GAP_CLEAR_MARGIN]) * speed:
        return False
    reaction_left = max(fs[F_REACTION, major] - fs[F_COMMIT_AGE, minor], 0.0)
    need = speed * reaction_left + speed * speed / (2.0 * kp[P_YIELD_DECEL])
    return d_major - d_minor - kp[P_LEN] - STOP_MARGIN < need


@njit(cache=True, inline="always")
def reach_beyond_half_width(phi: float, kp: np.ndarray) -> float:
    """How much further than half its width a car's body reaches across its lane [m].

    A rectangle at heading ``phi`` [rad] to its lane's tangent reaches ``0.5 (width
    |cos phi| + length |sin phi|)`` from its centre across the lane; this is that less half
    the width: 0 for a car along its lane, 0.43 m for the default 4.5 m x 1.8 m car at
    0.2 rad (mid lane change).
    """
    return 0.5 * (kp[P_WID] * (abs(math.cos(phi)) - 1.0) + kp[P_LEN] * abs(math.sin(phi)))


@njit(cache=True, inline="always")
def max_reach_beyond_half_width(kp: np.ndarray) -> float:
    """An upper bound of :func:`reach_beyond_half_width` over every heading [m].

    ``0.5 (hypot(width, length) - width)`` (1.52 m for the default car), the rectangle's
    half diagonal less half its width, plus 1 nm for rounding: a pre-test that spares the
    trigonometry for cars too far off to reach at any heading.
    """
    return 0.5 * (math.sqrt(kp[P_WID] ** 2 + kp[P_LEN] ** 2) - kp[P_WID]) + 1e-9


@njit(cache=True, inline="always")
def heading_to_ring(fs: np.ndarray, v: int) -> float:
    """Heading of vehicle ``v`` relative to the ring's direction of travel where it is [rad]."""
    return wrap_pi(fs[F_PSI, v] - math.atan2(fs[F_Y, v], fs[F_X, v]) - 0.5 * math.pi)


@njit(cache=True, inline="always")
def ring_arc_position(fs: np.ndarray, radius: float, v: int) -> float:
    """Arc length on a ring lane of radius ``radius`` [m] abreast of vehicle ``v`` [m]."""
    return mod_positive(math.atan2(fs[F_Y, v], fs[F_X, v]), TWO_PI) * radius


@njit(cache=True, inline="always")
def reaches_into_ring_lane(fs: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray, v: int,
                           lane: int) -> bool:
    """Whether the body of vehicle ``v`` (off the ring, on an exit arc) reaches into ``lane``.

    The test for a car of the other ring lane in :func:`driver_model`: its centre within
    ``width + OVERLAP_MARGIN`` of the lane's centre line, widened by how far its rectangle reaches
    across the ring at its heading to it (:func:`reach_beyond_half_width`).
    """
    off = abs(math.sqrt(fs[F_X, v] ** 2 + fs[F_Y, v] ** 2) - ring_radius[lane])
    reach = kp[P_WID] + OVERLAP_MARGIN
    if off >= reach + max_reach_beyond_half_width(kp):
        return False
    return off < reach + reach_beyond_half_width(heading_to_ring(fs, v), kp)


@njit(cache=True)
def driver_model(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, diverge_theta: np.ndarray,
                 conflicts: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray,
                 pieces: np.ndarray, npieces: np.ndarray, d_major: np.ndarray,
                 d_minor: np.ndarray, v: int) -> tuple[float, int, int]:
    """Noise-free human driver decision for vehicle ``v``.

    Returns:
        ``(acceleration [m/s^2] clipped to [-brake_max, idm_accel], lane change request in
        {-1, 0, 1}, commit now in {0, 1})``.
    """
    length = kp[P_LEN]
    look = kp[P_LOOK_AHEAD]
    gap = FAR
    v_lead = 0.0
    n_v = fs.shape[1]
    # (a) Vehicles ahead along the route; on the ring also those of the other lane whose
    # footprint reaches into this one (mid lane change, drifting), and those just off it on
    # an exit arc that still overlaps it.
    ring_lane = -1
    for p in range(npieces[v]):
        if pieces[v, p, PC_SEG] < 2:
            ring_lane = int(pieces[v, p, PC_SEG])
    r_v = math.sqrt(fs[F_X, v] ** 2 + fs[F_Y, v] ** 2)
    reach = kp[P_WID] + OVERLAP_MARGIN  # centre to lane centre (or v's) of an overlapping car
    reach_v = reach_beyond_half_width(fs[F_PHI, v], kp)
    far = reach + max_reach_beyond_half_width(kp)  # no car further off reaches in
    own = pieces[v]  # one view, not one per vehicle ahead
    # Off the ring on an exit arc, a car whose body still reaches into the lane it left
    # treats ring cars ahead on that lane as leaders.
    left_lane = -1
    left_s = 0.0
    if ins[I_STAGE, v] == EXIT_ARC and reaches_into_ring_lane(fs, ring_radius, kp, v,
                                                              ins[I_LANE, v]):
        left_lane = ins[I_LANE, v]
        left_s = ring_arc_position(fs, ring_radius[left_lane], v)
    for j in range(n_v):
        if j == v or ins[I_STATUS, j] != ACTIVE:
            continue
        stage_j = ins[I_STAGE, j]
        sj = seg_of(stage_j, ins[I_ARM_IN, j] if stage_j < RING else ins[I_ARM_OUT, j],
                    ins[I_LANE, j])
        s_j = fs[F_S, j]
        if stage_j == RING and ring_lane >= 0 and sj != ring_lane:
            r_j = math.sqrt(fs[F_X, j] ** 2 + fs[F_Y, j] ** 2)
            off_lane = abs(r_j - ring_radius[ring_lane])
            off_v = abs(r_j - r_v) if ins[I_STAGE, v] == RING else math.inf
            if off_lane < far or off_v < far + reach_v:  # near enough at some heading
                reach_j = reach + reach_beyond_half_width(fs[F_PHI, j], kp)
                if off_lane < reach_j or off_v < reach_j + reach_v:
                    s_j = s_j / ring_radius[sj] * ring_radius[ring_lane]
                    sj = ring_lane
        elif stage_j == EXIT_ARC and ring_lane >= 0 and \
                reaches_into_ring_lane(fs, ring_radius, kp, j, ins[I_LANE, j]):
            # Off the ring, its body still reaches into the lane it left: where it is
            # along that lane.
            sj = ins[I_LANE, j]
            s_j = ring_arc_position(fs, ring_radius[sj], j)
        d = path_distance(own, npieces[v], sj, s_j, ring_radius, DIVERGE_OVERLAP + length)
        if stage_j == RING and sj == left_lane:
            d = mod_positive(s_j - left_s, TWO_PI * ring_radius[sj])
            if d > DIVERGE_OVERLAP + length:
                continue
        if d >= 0.0 and d <= look and d - length < gap:
            gap = d - length
            v_lead = fs[F_V, j]
    gap_route = gap
    v_route = v_lead
    # (b) The other stream at each conflict point ahead, projected onto this path. One
    # priority rule, evaluated alike by both drivers (:func:`keeps_priority`): a circulating
    # driver keeps priority over a committed yielding-stream vehicle if it cannot stop behind
    # it at yield_decel_max after what is left of its reaction time; the committed driver
    # then stops short of the conflict if it still can (else the circulating one brakes at
    # its limit). Otherwise whoever is nearer the point goes first, and a circulating driver
    # yields to a nearer committed vehicle, once it has reacted, at most at yield_decel_max.
    gap_yield = FAR
    v_yield = 0.0
    gap_emergency = FAR
    v_emergency = 0.0
    speed_v = fs[F_V, v]
    for c in range(conflicts.shape[0]):
        minor = not math.isnan(d_minor[c, v])
        mine = d_minor[c, v] if minor else d_major[c, v]
        if math.isnan(mine) or mine < 0.0 or mine > look or \
                (minor and ins[I_COMMITTED, v] == 0):
            continue  # an uncommitted minor vehicle is handled by gap acceptance below
        clear = conflicts[c, CF_CLEAR] + 0.5 * length + 0.5 if conflicts[c, CF_KIND] == 0.0 \
            else 0.0
        stop_gap = mine - conflicts[c, CF_START] - 0.5 * length  # front to conflict start
        for j in range(n_v):
            if j == v:
                continue
            dj = d_major[c, j] if minor else d_minor[c, j]
            if math.isnan(dj) or dj < -clear or dj > look:
                continue
            nearer = dj < mine or (dj == mine and j < v)
            if minor:
                if nearer:
                    g = mine - dj - length
                    if g < gap:
                        gap = g
                        v_lead = fs[F_V, j]
                elif keeps_priority(fs, ins, conflicts, kp, c, j, v, dj, mine) and \
                        stop_gap >= speed_v * speed_v / (2.0 * kp[P_BRAKE_MAX]) and \
                        stop_gap < gap:
                    gap = stop_gap
                    v_lead = 0.0
                continue
            if not nearer or ins[I_COMMITTED, j] == 0 or \
                    fs[F_COMMIT_AGE, j] < fs[F_REACTION, v]:
                continue  # behind, not committed, or not yet reacted to
            g = mine - dj - length
            if not keeps_priority(fs, ins, conflicts, kp, c, v, j, mine, dj):
                if g < gap_yield:
                    gap_yield = g
                    v_yield = fs[F_V, j]
            elif dj - conflicts[c, CF_START] - 0.5 * length < \
                    fs[F_V, j] ** 2 / (2.0 * kp[P_BRAKE_MAX]) and g < gap_emergency:
                gap_emergency = g  # it can no longer stop short of the conflict
                v_emergency = fs[F_V, j]
    # (c) Stop line while the gap is refused.
    commit = 0
    d_yield = yield_distance(fs, ins, seg, v)
    if not math.isnan(d_yield) and d_yield <= look:
        speed = fs[F_V, v]
        if gap_accepted(fs, ins, conflicts, kp, d_major, d_minor, v) and \
                room_to_clear(fs, ins, conflicts, kp, d_minor, v, gap_route, v_route):
            if d_yield - 0.5 * length <= speed * speed / (2.0 * kp[P_IDM_B]) + 1.0:
                commit = 1
        elif d_yield - 0.5 * length < gap:
            gap = d_yield - 0.5 * length
            v_lead = 0.0
    a_max = max_accel(ins, kp, v)
    accel = idm_accel(fs[F_V, v], fs[F_V0, v], fs[F_HEADWAY, v], gap, v_lead, a_max, kp)
    if gap_yield < FAR:
        accel = min(accel, max(-kp[P_YIELD_DECEL],
                               idm_accel(fs[F_V, v], fs[F_V0, v], fs[F_HEADWAY, v], gap_yield,
                                         v_yield, a_max, kp)))
    if gap_emergency < FAR:
        accel = min(accel, idm_accel(fs[F_V, v], fs[F_V0, v], fs[F_HEADWAY, v], gap_emergency,
                                     v_emergency, a_max, kp))
    # Lane plan: move to the planned exit lane while the exit is near enough.
    request = 0
    lane = ins[I_LANE, v]
    plan = ins[I_PLAN_LANE, v]
    if ins[I_STAGE, v] == RING and plan != lane and fs[F_V, v] >= kp[P_LK_FULLV] and \
            not ins[I_TRAITS, v] & TRAIT_SKIP_EXIT_LC:
        rem = planned_lane_remaining(fs, ins, ring_radius, diverge_theta, v)
        if LC_WINDOW_MIN <= rem <= LC_WINDOW_MAX:
            request = 1 if plan > lane else -1
    return accel, request, commit


@njit(cache=True, inline="always")
def lane_exit_remaining(fs: np.ndarray, ins: np.ndarray, ring_radius: np.ndarray,
                        diverge_theta: np.ndarray, v: int, lane: int) -> float:
    """Arc length on ring lane ``lane`` to the next diverge point of ``v``'s exit arm [m].

    Measured from abreast of vehicle ``v`` (on the ring, in any lane), in ``[0, 2 pi
    R_lane)``.
    """
    theta = fs[F_S, v] / ring_radius[ins[I_LANE, v]]
    return ring_exit_arc_length(theta, ring_radius[lane],
                                diverge_theta[ins[I_ARM_OUT, v], lane]) - theta * ring_radius[lane]


@njit(cache=True, inline="always")
def planned_lane_remaining(fs: np.ndarray, ins: np.ndarray, ring_radius: np.ndarray,
                           diverge_theta: np.ndarray, v: int) -> float:
    """Arc length left on the planned exit lane before its next diverge point [m].

    For a vehicle on the ring; in ``[0, 2 pi R_plan)``, never negative: once past that point
    it is nearly a loop (:func:`exit_passed` tells the two apart).
    """
    return lane_exit_remaining(fs, ins, ring_radius, diverge_theta, v, ins[I_PLAN_LANE, v])


@njit(cache=True)
def exit_passed(fs: np.ndarray, ins: np.ndarray, ring_radius: np.ndarray,
                diverge_theta: np.ndarray, v: int, lane: int) -> bool:
    """Whether vehicle ``v`` (on the ring) is past its exit arm's diverge point on ``lane``.

    That exit is then more than half a loop further on (in ring angle) than the one ``v``'s
    route leaves its current lane from (``F_RING_EXIT_S``): leaving from ``lane`` would take
    it round once more. The two lanes' diverge points of one arm are less than half a loop
    apart, so an exit not yet reached is never mistaken for a passed one.
    """
    here = (fs[F_RING_EXIT_S, v] - fs[F_S, v]) / ring_radius[ins[I_LANE, v]]
    there = lane_exit_remaining(fs, ins, ring_radius, diverge_theta, v, lane) / \
        ring_radius[lane]
    return there > here + math.pi
