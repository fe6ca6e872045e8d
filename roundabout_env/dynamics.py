"""The one pure dynamics function ``step(state, controls, params, rng) -> state``.

CAVs follow the paper's kinematics in the Frenet frame of their lane (eq. dyna_roundabout,
with the radial erratum fixed: ``de/dt = v sin(phi)``, ``ds/dt = v cos(phi) / (1 + kappa e)``,
which on the ring is ``dtheta/dt = v cos(phi) / r``), integrated by explicit Euler with the
state of the start of the step, as printed. HDVs follow :mod:`roundabout_env.hdv` plus noise.
Lane changes go through ``LC(l, delta, Z)``. Then segment transitions, exits, collisions
(exact rectangle overlap; both vehicles leave the world, flagged) and off-road checks.

Speed: small kernels called per vehicle or per pair (here and in ``routes``, ``shapes``,
``geometry``, ``hdv`` and the safety modules) are ``@njit(inline="always")``: every call of
a compiled function that passes arrays updates their reference counts atomically, which
was about half of the time of a step and of ``safety.assess``. Rollouts reuse one set of
work arrays (:func:`step_kernel_into`), and the step works on borrowed views of its arrays,
which are not counted at all (:mod:`roundabout_env.borrow`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from roundabout_env.borrow import borrow
from roundabout_env.config import Params
from roundabout_env.geometry import (
    ENTRY_ARC,
    ENTRY_LINE,
    EXIT_ARC,
    EXIT_LINE,
    RING,
    SEG_KAPPA,
    SEG_LEN,
    point_drivable,
    seg_of,
    seg_pose,
    wrap_pi,
)
from roundabout_env.hdv import (
    driver_model,
    exit_passed,
    lane_keeper,
    noise_scales,
    stream_distances,
)
from roundabout_env.kernel_params import (
    NOISE_NONE,
    P_AMAX,
    P_BRAKE_MAX,
    P_DT,
    P_IDM_B,
    P_IDM_S0,
    P_LANE_W,
    P_LC_FRONT,
    P_LC_REAR,
    P_LEN,
    P_NOISE_MODE,
    P_PHIDOT_MAX,
    P_SIG_A,
    P_SIG_YAW,
    P_SPAWN_GAP,
    P_VMAX,
    P_WID,
)
from roundabout_env.routes import MAX_PIECES, ring_exit_arc_length, route_pieces
from roundabout_env.shapes import corners_overlap, point_rect_distance, rect_corners
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    EXITED,
    F_ACCEL,
    F_COMMIT_AGE,
    F_E,
    F_EXIT_TIME,
    F_ODOMETER,
    F_PHI,
    F_PSI,
    F_RING_EXIT_S,
    F_S,
    F_SPAWN_TIME,
    F_V,
    F_X,
    F_Y,
    F_YAW_RATE,
    I_ARM_IN,
    I_ARM_OUT,
    I_COMMITTED,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PARTNER,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    OFFROAD,
    TRAIT_CARELESS_LC,
    WAITING,
    WorldState,
)


@dataclass(frozen=True)
class Controls:
    """Commands for every vehicle slot; only CAV entries are read.

    Attributes:
        accel: ``[V]`` acceleration [m/s^2], within ``[-a_max, a_max]``.
        yaw_rate: ``[V]`` relative heading rate ``phi_dot`` [rad/s], within
            ``[-phi_dot_max, phi_dot_max]``; ignored where ``lane_keep``.
        lane_change: ``[V]`` int64 ``delta`` in ``{-1, 0, +1}`` (-1 inward, +1 outward).
        lane_keep: ``[V]`` bool, the lane keeper sets the heading rate (discrete actions).
    """

    accel: np.ndarray
    yaw_rate: np.ndarray
    lane_change: np.ndarray
    lane_keep: np.ndarray

    @classmethod
    def idle(cls, n_vehicles: int) -> Controls:
        """Zero acceleration, lane keeping, no lane change, for ``n_vehicles`` slots."""
        return cls(np.zeros(n_vehicles), np.zeros(n_vehicles),
                   np.zeros(n_vehicles, dtype=np.int64), np.ones(n_vehicles, dtype=np.bool_))


@njit(cache=True, inline="always")
def vehicle_seg(ins: np.ndarray, v: int) -> int:
    """Segment id vehicle ``v`` is on."""
    stage = ins[I_STAGE, v]
    arm = ins[I_ARM_IN, v] if stage < RING else ins[I_ARM_OUT, v]
    return seg_of(stage, arm, ins[I_LANE, v])


@njit(cache=True, inline="always")
def update_pose(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, v: int) -> None:
    """Recompute the world pose ``(x, y, psi)`` of vehicle ``v`` from its Frenet state."""
    x, y, h = seg_pose(seg, vehicle_seg(ins, v), fs[F_S, v], fs[F_E, v])
    fs[F_X, v] = x
    fs[F_Y, v] = y
    fs[F_PSI, v] = wrap_pi(h - fs[F_PHI, v])


@njit(cache=True)
def all_pieces(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
               diverge_theta: np.ndarray, ring_radius: np.ndarray, pieces: np.ndarray,
               npieces: np.ndarray) -> None:
    """Route pieces ``[V, MAX_PIECES, 4]`` of every active vehicle."""
    for v in range(fs.shape[1]):
        npieces[v] = 0
        if ins[I_STATUS, v] == ACTIVE:
            npieces[v] = route_pieces(seg, merge_theta, diverge_theta, ring_radius,
                                      ins[I_STAGE, v], ins[I_ARM_IN, v], ins[I_ARM_OUT, v],
                                      ins[I_LANE, v], fs[F_S, v], fs[F_RING_EXIT_S, v],
                                      pieces[v])


@njit(cache=True)
def route_paths(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
                diverge_theta: np.ndarray, conflicts: np.ndarray, ring_radius: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Route pieces and distances to every conflict point, for the driver model.

    Args:
        fs: ``[F, V]`` float world array (:mod:`roundabout_env.state`).
        ins: ``[I, V]`` int world array.
        seg: ``[34, N_SEG_COLS]`` segment table.
        merge_theta: ``[4, 2]`` entry merge angles [rad].
        diverge_theta: ``[4, 2]`` exit diverge angles [rad].
        conflicts: ``[C, N_CF_COLS]`` conflict table.
        ring_radius: ``[2]`` ring lane radii [m].

    Returns:
        ``(pieces [V, MAX_PIECES, 4], npieces [V], d_major [C, V], d_minor [C, V])``: each
        vehicle's route pieces ahead, their count, and the distance along its route to each
        conflict point as the major (priority) and the minor (yielding) stream [m].
    """
    n_v = fs.shape[1]
    n_c = conflicts.shape[0]
    pieces = np.empty((n_v, MAX_PIECES, 4))
    npieces = np.zeros(n_v, dtype=np.int64)
    d_major = np.empty((n_c, n_v))
    d_minor = np.empty((n_c, n_v))
    _paths_into(fs, ins, seg, merge_theta, diverge_theta, conflicts, ring_radius, pieces,
                npieces, d_major, d_minor)
    return pieces, npieces, d_major, d_minor


@njit(cache=True)
def _paths_into(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
                diverge_theta: np.ndarray, conflicts: np.ndarray, ring_radius: np.ndarray,
                pieces: np.ndarray, npieces: np.ndarray, d_major: np.ndarray,
                d_minor: np.ndarray) -> None:
    """:func:`route_paths` into given arrays.

    Shapes: ``pieces [V, MAX_PIECES, 4]``, ``npieces [V]``, ``d_major [C, V]``,
    ``d_minor [C, V]``.
    """
    all_pieces(fs, ins, seg, merge_theta, diverge_theta, ring_radius, pieces, npieces)
    stream_distances(fs, ins, conflicts, ring_radius, pieces, npieces, d_major, d_minor)


@njit(cache=True)
def lane_change_allowed(fs: np.ndarray, ins: np.ndarray, ring_radius: np.ndarray,
                        kp: np.ndarray, v: int, delta: int) -> bool:
    """``Z``: the target lane exists here and is free within the front and rear gaps.

    A vehicle counts as occupying the target lane if it is assigned to it on the ring or if
    its centre lies within 0.75 lane widths of the target centreline radius (so vehicles on
    entry and exit arcs and vehicles mid-way through a lane change are seen too).
    """
    return lane_change_allowed_within(fs, ins, ring_radius, kp, v, delta, kp[P_LC_REAR])


@njit(cache=True)
def lane_change_allowed_within(fs: np.ndarray, ins: np.ndarray, ring_radius: np.ndarray,
                               kp: np.ndarray, v: int, delta: int, rear_gap: float) -> bool:
    """:func:`lane_change_allowed` with the rear gap given [m].

    A careless human driver (``TRAIT_CARELESS_LC``) checks only for a vehicle alongside:
    its rear gap is one vehicle length, centre to centre.
    """
    if ins[I_STAGE, v] != RING:
        return False
    target = ins[I_LANE, v] + delta
    if target < 0 or target > 1:
        return False
    r_t = ring_radius[target]
    theta = math.atan2(fs[F_Y, v], fs[F_X, v])
    for j in range(fs.shape[1]):
        if j == v or ins[I_STATUS, j] != ACTIVE:
            continue
        rj = math.sqrt(fs[F_X, j] ** 2 + fs[F_Y, j] ** 2)
        assigned = ins[I_STAGE, j] == RING and ins[I_LANE, j] == target
        if not assigned and abs(rj - r_t) >= 0.75 * kp[P_LANE_W]:
            continue
        ahead = wrap_pi(math.atan2(fs[F_Y, j], fs[F_X, j]) - theta) * r_t
        if -rear_gap < ahead < kp[P_LC_FRONT]:
            return False
    return True


@njit(cache=True)
def lane_change_mask(fs: np.ndarray, ins: np.ndarray, slots: np.ndarray,
                     ring_radius: np.ndarray, kp: np.ndarray, n_accel: int) -> np.ndarray:
    """``[A, 3 * n_accel]`` int8 mask of discrete actions for each slot.

    Action ``n_accel * (delta + 1) + k`` is masked (0) where ``LC`` would refuse the lane
    change ``delta`` now.
    """
    out = np.ones((slots.shape[0], 3 * n_accel), dtype=np.int8)
    for a in range(slots.shape[0]):
        if ins[I_STATUS, slots[a]] != ACTIVE:
            continue
        for d in range(2):
            delta = 2 * d - 1
            if not lane_change_allowed(fs, ins, ring_radius, kp, slots[a], delta):
                out[a, n_accel * (delta + 1):n_accel * (delta + 2)] = 0
    return out


@njit(cache=True)
def apply_lane_change(fs: np.ndarray, ins: np.ndarray, diverge_theta: np.ndarray,
                      ring_radius: np.ndarray, v: int, delta: int) -> None:
    """Move vehicle ``v`` to the adjacent ring lane without moving it physically."""
    old = ins[I_LANE, v]
    new = old + delta
    theta = fs[F_S, v] / ring_radius[old]
    fs[F_S, v] = theta * ring_radius[new]
    fs[F_E, v] += ring_radius[old] - ring_radius[new]
    fs[F_RING_EXIT_S, v] = ring_exit_arc_length(theta, ring_radius[new],
                                                diverge_theta[ins[I_ARM_OUT, v], new])
    ins[I_LANE, v] = new


@njit(cache=True)
def lane_change_safe(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
                     diverge_theta: np.ndarray, conflicts: np.ndarray, ring_radius: np.ndarray,
                     kp: np.ndarray, v: int, delta: int) -> bool:
    """MOBIL's safety criterion for a human driver's lane change.

    After the change its own IDM acceleration must not be below ``-idm_decel``; the gap
    condition ``Z`` already keeps the new follower's gap.
    """
    f2 = fs.copy()
    i2 = ins.copy()
    apply_lane_change(f2, i2, diverge_theta, ring_radius, v, delta)
    pieces, npieces, d_major, d_minor = route_paths(f2, i2, seg, merge_theta, diverge_theta,
                                                    conflicts, ring_radius)
    a, _, _ = driver_model(f2, i2, seg, diverge_theta, conflicts, ring_radius, kp, pieces,
                           npieces, d_major, d_minor, v)
    return a >= -kp[P_IDM_B]


@njit(cache=True, inline="always")
def _advance_segments(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray,
                      merge_theta: np.ndarray, diverge_theta: np.ndarray,
                      ring_radius: np.ndarray, v: int) -> None:
    """Carry vehicle ``v`` over segment ends along its route; flag it exited at the end."""
    for _ in range(5):
        stage = ins[I_STAGE, v]
        lane = ins[I_LANE, v]
        if stage == RING:
            if fs[F_S, v] < fs[F_RING_EXIT_S, v]:
                return
            fs[F_S, v] -= fs[F_RING_EXIT_S, v]
            ins[I_STAGE, v] = EXIT_ARC
            ins[I_COMMITTED, v] = 1
            continue
        length = seg[vehicle_seg(ins, v), SEG_LEN]
        if fs[F_S, v] < length:
            return
        over = fs[F_S, v] - length
        if stage == ENTRY_LINE:
            ins[I_STAGE, v] = ENTRY_ARC
            ins[I_COMMITTED, v] = 1
            fs[F_S, v] = over
        elif stage == ENTRY_ARC:
            theta = merge_theta[ins[I_ARM_IN, v], lane]
            ins[I_STAGE, v] = RING
            ins[I_COMMITTED, v] = 0
            fs[F_S, v] = ring_radius[lane] * theta + over
            fs[F_RING_EXIT_S, v] = ring_exit_arc_length(theta, ring_radius[lane],
                                                        diverge_theta[ins[I_ARM_OUT, v], lane])
        elif stage == EXIT_ARC:
            ins[I_STAGE, v] = EXIT_LINE
            fs[F_S, v] = over
        else:
            fs[F_S, v] = length
            ins[I_STATUS, v] = EXITED
            return


@njit(cache=True)
def footprint_on_road(drivable: np.ndarray, fillets: np.ndarray, x: float, y: float,
                      psi: float, length: float, width: float, corners: np.ndarray) -> bool:
    """Whether the whole footprint lies on the drivable area (see ``geometry.py``)."""
    rect_corners(x, y, psi, length, width, corners)
    for q in range(4):
        if not point_drivable(drivable, fillets, corners[q, 0], corners[q, 1]):
            return False
    if point_rect_distance(0.0, 0.0, x, y, psi, length, width) <= drivable[0]:
        return False
    for f in range(fillets.shape[0]):
        if point_rect_distance(fillets[f, 0], fillets[f, 1], x, y, psi, length,
                               width) <= fillets[f, 2]:
            return False
    return True


@njit(cache=True)
def surely_on_road(e: float, phi: float, lane_width: float, width: float,
                   length: float) -> bool:
    """Cheap sufficient test that a footprint lies inside its own lane band.

    With ``|e| <= lane_width / 8`` and ``|phi| <= 0.2`` rad the footprint reaches at most
    ``|e| + width / 2 + (length / 2) sin(0.2) + sagitta`` from the lane centreline, under half
    a lane width for the default sizes, and every lane band is part of the drivable area.
    """
    reach = abs(e) + 0.5 * width + 0.5 * length * math.sin(min(abs(phi), 0.2)) + 0.15
    return abs(e) <= 0.125 * lane_width and abs(phi) <= 0.2 and reach < 0.5 * lane_width


@njit(cache=True)
def on_carriageway(e: float, lane: int, lane_width: float) -> bool:
    """Whether the centre lies on the two-lane carriageway of its direction of travel.

    Lane 0 (left/inner) may be left by half a lane to the left and 1.5 lanes to the right,
    lane 1 the other way round; on the ring that is the annulus between the island and the
    outer edge. Driving onto the opposite carriageway, or round the ring while still
    assigned to an entry or exit arc, counts as leaving the road: it would make the lane
    frame meaningless.
    """
    half = 0.5 * lane_width
    if lane == 0:
        return -half <= e <= half + lane_width
    return -half - lane_width <= e <= half


@njit(cache=True, inline="always")
def stopping_distance(v: float, brake: float, dt: float) -> float:
    """Distance a car braking at ``brake`` [m/s^2] from ``v`` [m/s] covers until it stands [m].

    Along a straight lane, in the world's step: each step moves a car ``v dt`` at the speed
    it had at the step's start and then brakes it by ``brake dt`` (not below 0), so the
    ``n = ceil(v / (brake dt))`` steps cover ``dt (n v - brake dt n (n - 1) / 2)``:
    ``v^2 / (2 brake) + v dt / 2``, plus up to ``brake dt^2 / 8`` where ``v / (brake dt)``
    is not a whole number.
    """
    n = math.ceil(v / (brake * dt))
    return dt * (n * v - brake * dt * n * (n - 1) / 2.0)


@njit(cache=True)
def spawn_waiting(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray, kp: np.ndarray,
                  t: float) -> None:
    """Put waiting vehicles whose time has come on their entry lane, if its start is free.

    The start is free if no vehicle on the lane is within ``start_spacing`` of it (centre
    to centre). A vehicle arrives at its drawn speed or, behind a slower queue, at the
    highest speed from which it stops ``min_gap`` behind the nearest vehicle ahead on the
    lane when both brake at the comfortable ``idm_decel`` (``v^2 <= v_lead^2 + 2 b (gap -
    s0)``): a driver coming up to the tail of a queue has slowed before it reaches it.
    """
    for v in range(fs.shape[1]):
        if ins[I_STATUS, v] != WAITING or fs[F_SPAWN_TIME, v] > t + 1e-9:
            continue
        sid = vehicle_seg(ins, v)
        free = True
        gap = np.inf
        v_lead = 0.0
        for j in range(fs.shape[1]):
            if ins[I_STATUS, j] != ACTIVE or vehicle_seg(ins, j) != sid:
                continue
            ahead = fs[F_S, j] - fs[F_S, v]
            if abs(ahead) < kp[P_SPAWN_GAP]:
                free = False
                break
            if ahead > 0.0 and ahead - kp[P_LEN] < gap:
                gap = ahead - kp[P_LEN]
                v_lead = fs[F_V, j]
        if free:
            ins[I_STATUS, v] = ACTIVE
            fs[F_SPAWN_TIME, v] = t
            if gap < np.inf:
                fs[F_V, v] = min(fs[F_V, v], math.sqrt(
                    v_lead * v_lead + 2.0 * kp[P_IDM_B] * max(gap - kp[P_IDM_S0], 0.0)))
            update_pose(fs, ins, seg, v)


@njit(cache=True)
def step_kernel(fs: np.ndarray, ins: np.ndarray, t: float, seg: np.ndarray,
                merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                kp: np.ndarray, accel_cmd: np.ndarray, yaw_cmd: np.ndarray,
                lc_cmd: np.ndarray, lane_keep: np.ndarray, noise: np.ndarray) -> None:
    """Advance the world in place by one step ``dt`` from time ``t`` (see module doc).

    Args:
        fs: ``[N_FLOAT, V]`` float state, modified in place.
        ins: ``[N_INT, V]`` int state, modified in place.
        t: time at the start of the step [s].
        seg: segment table (:class:`Geometry`).
        merge_theta: ``[4, 2]`` merge angles [rad].
        diverge_theta: ``[4, 2]`` diverge angles [rad].
        conflicts: ``[C, N_CF_COLS]`` conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ``[2]`` ring lane radii [m].
        kp: kernel parameters.
        accel_cmd: ``[V]`` CAV acceleration [m/s^2].
        yaw_cmd: ``[V]`` CAV relative heading rate [rad/s].
        lc_cmd: ``[V]`` CAV lane-change request in ``{-1, 0, 1}``.
        lane_keep: ``[V]`` CAVs whose heading rate the lane keeper sets.
        noise: ``[2, V]`` standard normal draws for HDV acceleration and heading-rate noise.
    """
    step_kernel_into(fs, ins, t, seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                     ring_radius, kp, accel_cmd, yaw_cmd, lc_cmd, lane_keep, noise,
                     step_buffers(fs.shape[1], conflicts.shape[0]))


@njit(cache=True)
def step_buffers(n_v: int, n_c: int) -> tuple:
    """Work arrays of :func:`step_kernel_into` for ``n_v`` vehicle slots and ``n_c`` conflicts.

    Returns:
        ``(pieces [V, MAX_PIECES, 4], npieces [V], d_major [C, V], d_minor [C, V], accel [V],
        request [V], commit [V], hit [V], corners_a [4, 2], corners_b [4, 2])``; their
        contents on entry do not matter.
    """
    return (np.empty((n_v, MAX_PIECES, 4)), np.zeros(n_v, dtype=np.int64),
            np.empty((n_c, n_v)), np.empty((n_c, n_v)), np.zeros(n_v),
            np.zeros(n_v, dtype=np.int64), np.zeros(n_v, dtype=np.int64),
            np.zeros(n_v, dtype=np.bool_), np.empty((4, 2)), np.empty((4, 2)))


@njit(cache=True)
def step_kernel_into(fs: np.ndarray, ins: np.ndarray, t: float, seg: np.ndarray,
                     merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                     drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                     kp: np.ndarray, accel_cmd: np.ndarray, yaw_cmd: np.ndarray,
                     lc_cmd: np.ndarray, lane_keep: np.ndarray, noise: np.ndarray,
                     buffers: tuple) -> None:
    """:func:`step_kernel` with its work arrays given (``step_buffers``), to reuse them.

    The one implementation of the step; rollouts (the safety prediction) allocate the
    buffers once and call this every step. It works on borrowed views of its arrays
    (:mod:`roundabout_env.borrow`), so the many small calls below count no references.
    """
    (fs, ins, seg, merge_theta, diverge_theta, conflicts, drivable, fillets, ring_radius, kp,
     accel_cmd, yaw_cmd, lc_cmd, lane_keep, noise) = borrow(
        (fs, ins, seg, merge_theta, diverge_theta, conflicts, drivable, fillets, ring_radius,
         kp, accel_cmd, yaw_cmd, lc_cmd, lane_keep, noise))
    pieces, npieces, d_major, d_minor, accel, request, commit, hit, corners_a, corners_b = \
        borrow(buffers)
    n_v = fs.shape[1]
    dt = kp[P_DT]
    length = kp[P_LEN]
    width = kp[P_WID]
    spawn_waiting(fs, ins, seg, kp, t)
    # Route pieces and conflict distances feed only the human driver model.
    for v in range(n_v):
        if ins[I_STATUS, v] == ACTIVE and ins[I_IS_CAV, v] == 0:
            _paths_into(fs, ins, seg, merge_theta, diverge_theta, conflicts, ring_radius,
                        pieces, npieces, d_major, d_minor)
            break

    # Decisions, all from the state at the start of the step.
    accel[:] = 0.0
    request[:] = 0
    commit[:] = 0
    for v in range(n_v):
        ins[I_LC_RESULT, v] = 0
        if ins[I_STATUS, v] != ACTIVE:
            continue
        if ins[I_IS_CAV, v] == 1:
            accel[v] = accel_cmd[v]
            request[v] = lc_cmd[v]
        else:
            a, req, com = driver_model(fs, ins, seg, diverge_theta, conflicts, ring_radius, kp,
                                       pieces, npieces, d_major, d_minor, v)
            accel[v] = a
            request[v] = req
            commit[v] = com
    for v in range(n_v):
        if commit[v] == 1:
            ins[I_COMMITTED, v] = 1

    # LC(l, delta, Z), in slot order so two vehicles never take the same gap.
    for v in range(n_v):
        if ins[I_STATUS, v] != ACTIVE:
            continue
        if ins[I_IS_CAV, v] == 0 and ins[I_STAGE, v] == RING and \
                ins[I_PLAN_LANE, v] != ins[I_LANE, v] and \
                exit_passed(fs, ins, ring_radius, diverge_theta, v, ins[I_PLAN_LANE, v]):
            ins[I_PLAN_LANE, v] = ins[I_LANE, v]  # too late: leave from the current lane
        if request[v] == 0:
            continue
        rear = kp[P_LEN] if ins[I_TRAITS, v] & TRAIT_CARELESS_LC else kp[P_LC_REAR]
        if lane_change_allowed_within(fs, ins, ring_radius, kp, v, request[v], rear) and (
                ins[I_IS_CAV, v] == 1 or lane_change_safe(fs, ins, seg, merge_theta,
                                                          diverge_theta, conflicts,
                                                          ring_radius, kp, v, request[v])):
            apply_lane_change(fs, ins, diverge_theta, ring_radius, v, request[v])
            ins[I_LC_RESULT, v] = 1
        else:
            ins[I_LC_RESULT, v] = -1

    # Kinematics.
    noisy = kp[P_NOISE_MODE] != NOISE_NONE
    for v in range(n_v):
        if ins[I_STATUS, v] != ACTIVE:
            continue
        speed = fs[F_V, v]
        e = fs[F_E, v]
        phi = fs[F_PHI, v]
        a = accel[v]
        if ins[I_IS_CAV, v] == 1:
            yaw = lane_keeper(e, phi, speed, kp) if lane_keep[v] else yaw_cmd[v]
        else:
            yaw = lane_keeper(e, phi, speed, kp)
            if noisy:
                ma, my = noise_scales(ins[I_LANE, v], fs[F_X, v], fs[F_Y, v], kp)
                a += noise[0, v] * kp[P_SIG_A] * ma
                yaw += noise[1, v] * kp[P_SIG_YAW] * my
            a = max(-kp[P_BRAKE_MAX], min(kp[P_AMAX], a))
            yaw = max(-kp[P_PHIDOT_MAX], min(kp[P_PHIDOT_MAX], yaw))
        kappa = seg[vehicle_seg(ins, v), SEG_KAPPA]
        ds = speed * math.cos(phi) / (1.0 + kappa * e) * dt
        fs[F_S, v] += ds
        fs[F_E, v] = e + speed * math.sin(phi) * dt
        fs[F_V, v] = max(0.0, min(kp[P_VMAX], speed + a * dt))
        fs[F_PHI, v] = wrap_pi(phi + yaw * dt)
        fs[F_ACCEL, v] = a
        fs[F_YAW_RATE, v] = yaw
        fs[F_ODOMETER, v] += ds
        _advance_segments(fs, ins, seg, merge_theta, diverge_theta, ring_radius, v)
        fs[F_COMMIT_AGE, v] = fs[F_COMMIT_AGE, v] + dt if ins[I_COMMITTED, v] == 1 else 0.0
        if ins[I_STATUS, v] == ACTIVE:
            update_pose(fs, ins, seg, v)

    t_end = t + dt
    reach2 = length * length + width * width
    hit[:] = False
    for v in range(n_v):
        if ins[I_STATUS, v] != ACTIVE:
            continue
        rect_corners(fs[F_X, v], fs[F_Y, v], fs[F_PSI, v], length, width, corners_a)
        for j in range(v + 1, n_v):
            if ins[I_STATUS, j] != ACTIVE:
                continue
            dx = fs[F_X, j] - fs[F_X, v]
            dy = fs[F_Y, j] - fs[F_Y, v]
            if dx * dx + dy * dy > reach2:
                continue
            rect_corners(fs[F_X, j], fs[F_Y, j], fs[F_PSI, j], length, width, corners_b)
            if corners_overlap(corners_a, corners_b):
                hit[v] = True
                hit[j] = True
                ins[I_PARTNER, v] = j
                ins[I_PARTNER, j] = v
    for v in range(n_v):
        if ins[I_STATUS, v] != ACTIVE:
            if ins[I_STATUS, v] == EXITED and fs[F_EXIT_TIME, v] < 0.0:
                fs[F_EXIT_TIME, v] = t_end
            continue
        if hit[v]:
            ins[I_STATUS, v] = COLLIDED
        elif not on_carriageway(fs[F_E, v], ins[I_LANE, v], kp[P_LANE_W]) or not (
                surely_on_road(fs[F_E, v], fs[F_PHI, v], kp[P_LANE_W], width, length)
                or footprint_on_road(drivable, fillets, fs[F_X, v], fs[F_Y, v], fs[F_PSI, v],
                                     length, width, corners_a)):
            ins[I_STATUS, v] = OFFROAD
        if ins[I_STATUS, v] != ACTIVE:
            fs[F_EXIT_TIME, v] = t_end


def step(state: WorldState, controls: Controls, params: Params,
         rng: np.random.Generator) -> WorldState:
    """Advance the world by one step ``dt``; the input state is not modified.

    Args:
        state: world at time ``t``.
        controls: commands for the CAV slots (HDV entries are ignored).
        params: world parameters.
        rng: source of the HDV noise (two standard normals per slot and step, drawn only
            when the noise model is not ``"none"``).

    Returns:
        The world at ``t + dt``.
    """
    kp = params.kernel
    out = state.copy()
    n = state.n
    noise = rng.standard_normal((2, n)) if kp[P_NOISE_MODE] != NOISE_NONE else np.zeros((2, n))
    step_kernel(out.f, out.i, state.t, *params.geometry.kernel_arrays, kp,
                controls.accel, controls.yaw_rate, controls.lane_change, controls.lane_keep,
                noise)
    out.steps = state.steps + 1
    out.t = out.steps * params.dynamics.dt
    return out


def driver_decisions(state: WorldState, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free human-driver decisions for every active slot, CAVs included.

    This is the HDV model of :func:`step` evaluated on ``state``; the IDM policies use it.

    Returns:
        ``(acceleration [V] in m/s^2, lane-change request [V] in {-1, 0, 1})``; zeros for
        inactive slots.
    """
    return driver_decisions_kernel(state.f, state.i, *params.geometry.kernel_arrays, params.kernel)


@njit(cache=True)
def driver_decisions_kernel(fs: np.ndarray, ins: np.ndarray, seg: np.ndarray,
                            merge_theta: np.ndarray, diverge_theta: np.ndarray,
                            conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                            ring_radius: np.ndarray, kp: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Kernel of :func:`driver_decisions` on raw arrays.

    Args:
        fs: ``[F, V]`` float world array.
        ins: ``[I, V]`` int world array.
        seg: ``[34, N_SEG_COLS]`` segment table.
        merge_theta: ``[4, 2]`` entry merge angles [rad].
        diverge_theta: ``[4, 2]`` exit diverge angles [rad].
        conflicts: ``[C, N_CF_COLS]`` conflict table.
        drivable: ``[N_DA]`` drivable-area scalars.
        fillets: ``[8, N_FL_COLS]`` curb arcs.
        ring_radius: ``[2]`` ring lane radii [m].
        kp: kernel parameter vector (:attr:`roundabout_env.config.Params.kernel`).

    Returns:
        ``(accel [V] in m/s^2, lane-change request [V] in {-1, 0, 1})``.
    """
    n_v = fs.shape[1]
    pieces, npieces, d_major, d_minor = route_paths(fs, ins, seg, merge_theta, diverge_theta,
                                                    conflicts, ring_radius)
    accel = np.zeros(n_v)
    request = np.zeros(n_v, dtype=np.int64)
    for v in range(n_v):
        if ins[I_STATUS, v] == ACTIVE:
            a, req, _ = driver_model(fs, ins, seg, diverge_theta, conflicts, ring_radius, kp,
                                     pieces, npieces, d_major, d_minor, v)
            accel[v] = max(-kp[P_BRAKE_MAX], min(kp[P_AMAX], a))
            request[v] = req
    return accel, request
