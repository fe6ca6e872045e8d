"""Road geometry: the lane graph, Frenet conversions, conflict points and drivable area.

Conventions (docs/design.md, "Road geometry (defaults)"):

* The ring is centred at the origin; traffic circulates counter-clockwise (right-hand
  traffic). Arm ``k`` points along the angle ``alpha_k = k * pi / 2``.
* Every lane is a *segment*: a straight line or a circular arc, with arc length ``s`` [m]
  from its start. The lateral offset ``e`` [m] is positive to the **right** of the direction
  of travel and the relative heading ``phi`` [rad] is positive when the vehicle points to the
  right of the lane tangent. On the ring, right is outward, so ``r = R_lane + e`` and
  ``theta = s / R_lane``: exactly the paper's polar frame, with ``dr/dt = v sin(phi)``.
* The curvature ``kappa`` is positive for left turns (the ring) and negative for right turns
  (the entry and exit arcs), so ``ds/dt = v cos(phi) / (1 + kappa e)`` on every segment.
* Segment ids: ``0`` inner ring, ``1`` outer ring, then per arm ``k`` and lane ``j`` (0 =
  left lane, feeding or fed by the inner ring lane; 1 = right lane, outer ring lane):
  entry line ``2 + 8k + j``, entry arc ``4 + 8k + j``, exit arc ``6 + 8k + j``, exit line
  ``8 + 8k + j``. Every junction is tangent-continuous, so ``e`` and ``phi`` carry over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from roundabout_env.road_config import RoadConfig
from roundabout_env.shapes import point_rect_distance, point_segment_distance, rect_corners

N_ARMS = 4
N_LANES = 2
TWO_PI = 2.0 * math.pi

# Stages of a route, in order.
ENTRY_LINE = 0
ENTRY_ARC = 1
RING = 2
EXIT_ARC = 3
EXIT_LINE = 4
STAGE_NAMES = ("entry_line", "entry_arc", "ring", "exit_arc", "exit_line")

# Columns of the segment table.
SEG_KIND = 0  # 0 line, 1 arc
SEG_LEN = 1  # length [m]; for the ring lanes the circumference
SEG_X0 = 2  # line start x [m]
SEG_Y0 = 3  # line start y [m]
SEG_H0 = 4  # line heading [rad]
SEG_CX = 5  # arc centre x [m]
SEG_CY = 6  # arc centre y [m]
SEG_RAD = 7  # arc radius [m]
SEG_A0 = 8  # arc: polar angle of the start point about the centre [rad]
SEG_SGN = 9  # arc: +1 counter-clockwise, -1 clockwise
SEG_KAPPA = 10  # signed curvature [1/m]
N_SEG_COLS = 11

# Columns of the conflict table (one row per crossing or merge with a ring lane).
CF_KIND = 0  # 0 crossing, 1 merge
CF_ARM = 1
CF_MAJOR_SEG = 2  # ring lane segment of the priority stream
CF_MAJOR_S = 3  # arc length of the point on that ring lane, in [0, circumference) [m]
CF_MINOR_SEG = 4  # entry or exit arc segment of the yielding stream
CF_MINOR_S = 5  # arc length of the point on that arc [m]
CF_X = 6
CF_Y = 7
CF_IS_EXIT = 8  # 1 for the exit crossing, 0 for entry conflicts
CF_CLEAR = 9  # centre distance past the point after which a vehicle has cleared it [m]
CF_LEAD_IN = 10  # distance on the major lane from the entry's reference line to the point [m]
CF_START = 11  # distance before the point, along the arc, where the two lanes first touch [m]
N_CF_COLS = 12
CONFLICT_KIND_NAMES = ("crossing", "merge")

# Scalars of the drivable area.
DA_R_ISLAND = 0
DA_R_OUTER = 1
DA_HALF_ROAD = 2  # half width of an arm carriageway (entry + exit lanes)
DA_STRIP_X0 = 3  # arm-frame x where an arm strip starts
DA_X_END = 4  # arm-frame x where the arms end
N_DA = 5

# Columns of the fillet table (curb arcs between an arm edge and the ring's outer edge).
FL_CX = 0
FL_CY = 1
FL_RAD = 2
FL_A_LO = 3  # polar angle range about the centre that the curb arc spans [rad]
FL_A_HI = 4
FL_R_MAX = 5  # largest distance from the centre of a point of the fillet region [m]
FL_ARM = 6
FL_SIDE = 7  # +1 entry side, -1 exit side
N_FL_COLS = 8


def seg_id(stage: int, arm: int, lane: int) -> int:
    """Segment id of ``stage`` for ``arm`` and ``lane`` (the ring ignores ``arm``)."""
    if stage == RING:
        return lane
    return 2 + 8 * arm + 2 * (stage if stage < RING else stage - 1) + lane


@njit(cache=True)
def seg_of(stage: int, arm: int, lane: int) -> int:
    """Numba twin of :func:`seg_id` (same formula, used inside kernels)."""
    if stage == RING:
        return lane
    k = stage if stage < RING else stage - 1
    return 2 + 8 * arm + 2 * k + lane


@dataclass(frozen=True, eq=False)
class Geometry:
    """Arrays describing the road, shared read-only by every kernel.

    Attributes:
        seg: ``[34, N_SEG_COLS]`` segment table.
        merge_theta: ``[4, 2]`` ring angle where the entry arc of (arm, lane) joins the ring
            [rad].
        diverge_theta: ``[4, 2]`` ring angle where the exit arc of (arm, lane) leaves [rad].
        conflicts: ``[C, N_CF_COLS]`` crossings and merges between arcs and ring lanes.
        drivable: ``[N_DA]`` scalars of the drivable area.
        fillets: ``[8, N_FL_COLS]`` curb arcs.
        ring_radius: ``[2]`` ring lane centreline radii [m].
        lane_width: lane width [m].
    """

    seg: np.ndarray
    merge_theta: np.ndarray
    diverge_theta: np.ndarray
    conflicts: np.ndarray
    drivable: np.ndarray
    fillets: np.ndarray
    ring_radius: np.ndarray
    lane_width: float

    @property
    def kernel_arrays(self) -> tuple[np.ndarray, ...]:
        """The road arrays in the order the kernels take them.

        ``(seg, merge_theta, diverge_theta, conflicts, drivable, fillets, ring_radius)``: the
        arguments that follow ``fs, ins, t`` of :func:`roundabout_env.dynamics.step_kernel`,
        the prediction, the safety assessment and the planners' rollouts.
        """
        return (self.seg, self.merge_theta, self.diverge_theta, self.conflicts, self.drivable,
                self.fillets, self.ring_radius)

    @property
    def yield_line_xy(self) -> np.ndarray:
        """``[4, 2, 2]`` world position of the yield line centre of each entry lane [m]."""
        out = np.zeros((N_ARMS, N_LANES, 2))
        for k in range(N_ARMS):
            for j in range(N_LANES):
                row = self.seg[seg_id(ENTRY_ARC, k, j)]
                out[k, j] = _arc_point(row, 0.0)
        return out


def _rot(angle: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return c * x - s * y, s * x + c * y


def _arc_point(row: np.ndarray, s: float) -> np.ndarray:
    ang = row[SEG_A0] + row[SEG_SGN] * s / row[SEG_RAD]
    return np.array([row[SEG_CX] + row[SEG_RAD] * math.cos(ang),
                     row[SEG_CY] + row[SEG_RAD] * math.sin(ang)])


def _line_row(x0: float, y0: float, h: float, length: float) -> np.ndarray:
    row = np.zeros(N_SEG_COLS)
    row[SEG_KIND] = 0
    row[SEG_LEN] = length
    row[SEG_X0], row[SEG_Y0], row[SEG_H0] = x0, y0, h
    return row


def _arc_row(cx: float, cy: float, rad: float, a0: float, sgn: float, length: float) -> np.ndarray:
    row = np.zeros(N_SEG_COLS)
    row[SEG_KIND] = 1
    row[SEG_LEN] = length
    row[SEG_CX], row[SEG_CY], row[SEG_RAD] = cx, cy, rad
    row[SEG_A0], row[SEG_SGN] = a0, sgn
    row[SEG_KAPPA] = sgn / rad
    return row


def _wrap_2pi(a: float) -> float:
    return a % TWO_PI


@lru_cache(maxsize=16)
def build_geometry(road: RoadConfig) -> Geometry:
    """Build the lane graph of the dual-lane roundabout.

    Args:
        road: geometry parameters.

    Returns:
        The read-only :class:`Geometry` (cached per ``road``).
    """
    w = road.lane_width
    radii = np.array([road.inner_radius, road.inner_radius + w])
    lane_y = np.array([w / 2, 3 * w / 2])  # arm-frame lateral offset of lane j's centreline
    seg = np.zeros((2 + 8 * N_ARMS, N_SEG_COLS))
    for lane in range(N_LANES):
        seg[lane] = _arc_row(0.0, 0.0, radii[lane], 0.0, 1.0, TWO_PI * radii[lane])

    # Arm-frame tangent points (arm 0, along +x); rotated for the other arms.
    def tangent(rho: float, lane: int) -> tuple[float, float]:
        yc = lane_y[lane] + rho
        xc = math.sqrt((radii[lane] + rho) ** 2 - yc ** 2)
        return xc, math.atan2(yc, xc)

    entry_t = [tangent(road.entry_arc_radius, j) for j in range(N_LANES)]
    exit_t = [tangent(road.exit_arc_radius, j) for j in range(N_LANES)]
    x_end = max(max(t[0] for t in entry_t), max(t[0] for t in exit_t)) + road.arm_length

    merge_theta = np.zeros((N_ARMS, N_LANES))
    diverge_theta = np.zeros((N_ARMS, N_LANES))
    for k in range(N_ARMS):
        alpha = k * math.pi / 2
        for j in range(N_LANES):
            # Entry line: from x_end towards the ring, heading alpha + pi.
            rho = road.entry_arc_radius
            xc, th_in = entry_t[j]
            x0, y0 = _rot(alpha, x_end, lane_y[j])
            seg[seg_id(ENTRY_LINE, k, j)] = _line_row(x0, y0, alpha + math.pi, x_end - xc)
            # Entry arc: clockwise around C = (xc, y_j + rho), from (xc, y_j) to the ring.
            cx, cy = _rot(alpha, xc, lane_y[j] + rho)
            sweep = math.pi / 2 - th_in
            seg[seg_id(ENTRY_ARC, k, j)] = _arc_row(cx, cy, rho, alpha - math.pi / 2, -1.0,
                                                    rho * sweep)
            merge_theta[k, j] = _wrap_2pi(alpha + th_in)
            # Exit arc: clockwise around C = (xc, -(y_j + rho)), from the ring to (xc, -y_j).
            rho = road.exit_arc_radius
            xc, th_out = exit_t[j]
            cx, cy = _rot(alpha, xc, -(lane_y[j] + rho))
            a0 = alpha + math.pi / 2 + (math.pi / 2 - th_out)
            seg[seg_id(EXIT_ARC, k, j)] = _arc_row(cx, cy, rho, a0, -1.0,
                                                   rho * (math.pi / 2 - th_out))
            diverge_theta[k, j] = _wrap_2pi(alpha - th_out)
            x0, y0 = _rot(alpha, xc, -lane_y[j])
            seg[seg_id(EXIT_LINE, k, j)] = _line_row(x0, y0, alpha, x_end - xc)

    conflicts = _conflicts(seg, radii, merge_theta, w)
    r_island = radii[0] - w / 2
    r_outer = radii[1] + w / 2
    half_road = 2 * w
    drivable = np.zeros(N_DA)
    drivable[DA_R_ISLAND] = r_island
    drivable[DA_R_OUTER] = r_outer
    drivable[DA_HALF_ROAD] = half_road
    drivable[DA_STRIP_X0] = math.sqrt(r_outer ** 2 - half_road ** 2)
    drivable[DA_X_END] = x_end + 10.0  # room for vehicles spawning or leaving at the ends
    fillets = _fillets(road, radii, lane_y, r_outer, half_road)
    arrays = (seg, merge_theta, diverge_theta, conflicts, drivable, fillets, radii)
    for a in arrays:
        a.setflags(write=False)
    return Geometry(seg, merge_theta, diverge_theta, conflicts, drivable, fillets, radii, w)


def _arc_circle_crossing(row: np.ndarray, radius: float) -> float:
    """Arc length along an arc segment where it crosses the origin circle ``radius``."""
    c = np.array([row[SEG_CX], row[SEG_CY]])
    dc = float(np.hypot(*c))
    rho = row[SEG_RAD]
    cos_a = (radius ** 2 + dc ** 2 - rho ** 2) / (2 * radius * dc)
    base = math.atan2(c[1], c[0])
    best = math.nan
    for sign in (-1.0, 1.0):
        ang = base + sign * math.acos(max(-1.0, min(1.0, cos_a)))
        p = radius * np.array([math.cos(ang), math.sin(ang)])
        about = math.atan2(p[1] - c[1], p[0] - c[0])
        s = ((about - row[SEG_A0]) * row[SEG_SGN]) % TWO_PI * rho
        if s <= row[SEG_LEN] and (math.isnan(best) or s < best):
            best = s
    if math.isnan(best):
        raise ValueError("arc does not cross the ring lane: check RoadConfig")
    return best


def _conflict_start(arc: np.ndarray, s_point: float, radius: float, lane_width: float,
                    from_ring: bool) -> float:
    """Arc distance before ``s_point`` at which the arc's and the ring lane's bands touch [m].

    The bands touch where the arc's centreline comes within a lane width of the ring lane
    of ``radius``. Sampled every 5 cm. ``from_ring``: the arc leaves the ring (an exit),
    so the conflict starts at the arc's beginning.
    """
    if from_ring:
        return s_point
    s = s_point
    while s > 0.0:
        p = _arc_point(arc, s - 0.05)
        if abs(math.hypot(p[0], p[1]) - radius) >= lane_width:
            break
        s -= 0.05
    return s_point - s


def _conflicts(seg: np.ndarray, radii: np.ndarray, merge_theta: np.ndarray,
               lane_width: float) -> np.ndarray:
    """One row per crossing or merge between an arc and a ring lane.

    ``CF_CLEAR`` of a crossing is half a lane width over the sine of the crossing angle: how
    far past the point a centre is out of the other lane's band (``hdv.py`` adds half a
    vehicle length and a margin); merges have 0. ``CF_LEAD_IN`` is how far along its ring
    lane a priority vehicle still has to go from the entry's reference line (the radial line
    through the left entry arc's outer-lane crossing, where HCM's critical headway is
    measured, "in front of the entry") to the point; 0 for the exit crossing. ``CF_START``
    is how far before the point, along the arc, the physical conflict starts: the arc's
    centreline comes within a lane width of the ring lane's, so the two lanes' bands touch
    (about 8-9 m before a merge point with the default road).
    """
    rows = []
    for k in range(N_ARMS):
        # Left entry lane crosses the outer ring lane, then merges into the inner lane.
        for is_exit, stage in ((0, ENTRY_ARC), (1, EXIT_ARC)):
            arc = seg[seg_id(stage, k, 0)]
            s_arc = _arc_circle_crossing(arc, radii[1])
            p = _arc_point(arc, s_arc)
            theta = _wrap_2pi(math.atan2(p[1], p[0]))
            ang = arc[SEG_A0] + arc[SEG_SGN] * s_arc / arc[SEG_RAD]
            arc_heading = ang + arc[SEG_SGN] * 0.5 * math.pi
            crossing = abs(math.sin(arc_heading - (theta + 0.5 * math.pi)))
            clear = 0.5 * lane_width / max(crossing, 0.2)
            if is_exit == 0:
                theta_ref = theta
            rows.append([0, k, 1, theta * radii[1], seg_id(stage, k, 0), s_arc, p[0], p[1],
                         is_exit, clear, 0.0,
                         _conflict_start(arc, s_arc, radii[1], lane_width, is_exit == 1)])
        for j in range(N_LANES):
            arc = seg[seg_id(ENTRY_ARC, k, j)]
            p = _arc_point(arc, arc[SEG_LEN])
            lead_in = _wrap_2pi(merge_theta[k, j] - theta_ref) * radii[j]
            rows.append([1, k, j, merge_theta[k, j] * radii[j], seg_id(ENTRY_ARC, k, j),
                         arc[SEG_LEN], p[0], p[1], 0, 0.0, lead_in,
                         _conflict_start(arc, arc[SEG_LEN], radii[j], lane_width, False)])
    return np.array(rows, dtype=np.float64)


def _fillets(road: RoadConfig, radii: np.ndarray, lane_y: np.ndarray, r_outer: float,
             half_road: float) -> np.ndarray:
    rows = []
    w = road.lane_width
    for k in range(N_ARMS):
        alpha = k * math.pi / 2
        for side, rho in ((1.0, road.entry_arc_radius), (-1.0, road.exit_arc_radius)):
            yc = lane_y[1] + rho
            xc = math.sqrt((radii[1] + rho) ** 2 - yc ** 2)
            rad = rho - w / 2  # right edge of the right lane
            # Local (arm-frame, side folded to +y) angles: arm edge tangent at -pi/2,
            # ring tangent towards the origin.
            a_ring = math.atan2(-yc, -xc)
            x_corner = math.sqrt(r_outer ** 2 - half_road ** 2)
            r_max = math.hypot(x_corner - xc, half_road - yc)
            cx, cy = _rot(alpha, xc, side * yc)
            if side > 0:
                lo, hi = a_ring + alpha, -math.pi / 2 + alpha
            else:
                lo, hi = math.pi / 2 + alpha, -a_ring + alpha
            rows.append([cx, cy, rad, lo, hi, r_max, k, side])
    return np.array(rows, dtype=np.float64)


# ----------------------------------------------------------------------------------------
# Kernels
# ----------------------------------------------------------------------------------------


@njit(cache=True)
def arc_conflict_rows(sid: int) -> tuple[int, int]:
    """Rows of the conflict table whose minor stream runs on segment ``sid``; -1 for none.

    :func:`_conflicts` writes four rows per arm ``k``: ``4k`` the left entry arc crossing the
    outer lane, ``4k + 1`` the left exit arc crossing it, ``4k + 2`` and ``4k + 3`` the merges
    of the left and right entry arcs. Ring lanes and straight lines return ``(-1, -1)``.
    """
    if sid < 2:
        return -1, -1
    k, rest = divmod(sid - 2, 8)
    kind, lane = divmod(rest, 2)
    if kind == 1:  # entry arc
        return (4 * k, 4 * k + 2) if lane == 0 else (4 * k + 3, -1)
    if kind == 2 and lane == 0:  # left exit arc
        return 4 * k + 1, -1
    return -1, -1


@njit(cache=True, inline="always")
def seg_pose(seg: np.ndarray, sid: int, s: float, e: float) -> tuple[float, float, float]:
    """World pose of the point at arc length ``s`` and lateral offset ``e`` on a segment.

    Args:
        seg: segment table ``[S, N_SEG_COLS]``.
        sid: segment id.
        s: arc length [m] (any real for the periodic ring lanes).
        e: lateral offset, positive to the right [m].

    Returns:
        ``(x [m], y [m], path heading [rad])``.
    """
    row = seg[sid]
    if row[SEG_KIND] == 0.0:
        h = row[SEG_H0]
        c = math.cos(h)
        sn = math.sin(h)
        return row[SEG_X0] + s * c + e * sn, row[SEG_Y0] + s * sn - e * c, h
    sgn = row[SEG_SGN]
    ang = row[SEG_A0] + sgn * s / row[SEG_RAD]
    # The right normal points away from the centre on a left (ccw) turn.
    rr = row[SEG_RAD] + sgn * e
    return (row[SEG_CX] + rr * math.cos(ang), row[SEG_CY] + rr * math.sin(ang),
            ang + sgn * 0.5 * math.pi)


@njit(cache=True, inline="always")
def mod_positive(a: float, b: float) -> float:
    """``a % b`` for ``b > 0``: Python's float modulo, bit for bit.

    Where ``-b < a < b`` (angles and arc lengths nearly always are) the result is ``a`` or
    ``a + b``, exactly what the modulo computes there, without its ``fmod`` call (a tenth of
    the time of ``safety.assess`` went to ``fmod``).
    """
    if 0.0 < a < b:
        return a
    if -b < a < 0.0:
        return a + b
    return a % b


@njit(cache=True)
def wrap_pi(a: float) -> float:
    """Wrap an angle to ``[-pi, pi)`` [rad]."""
    return mod_positive(a + math.pi, 2.0 * math.pi) - math.pi


@njit(cache=True)
def _angle_in(a: float, lo: float, hi: float) -> bool:
    """Whether angle ``a`` lies on the ccw arc from ``lo`` to ``hi``."""
    span = mod_positive(hi - lo, 2.0 * math.pi)
    return mod_positive(a - lo, 2.0 * math.pi) <= span


@njit(cache=True)
def point_drivable(drivable: np.ndarray, fillets: np.ndarray, x: float, y: float) -> bool:
    """Whether a point lies on the drivable area (ring, arms and curb fillets)."""
    r = math.sqrt(x * x + y * y)
    if r < drivable[DA_R_ISLAND]:
        return False
    if r <= drivable[DA_R_OUTER]:
        return True
    for k in range(N_ARMS):
        alpha = k * 0.5 * math.pi
        c = math.cos(alpha)
        s = math.sin(alpha)
        lx = x * c + y * s
        ly = -x * s + y * c
        if drivable[DA_STRIP_X0] <= lx <= drivable[DA_X_END] and abs(ly) <= drivable[DA_HALF_ROAD]:
            return True
    for f in range(fillets.shape[0]):
        dx = x - fillets[f, FL_CX]
        dy = y - fillets[f, FL_CY]
        d = math.sqrt(dx * dx + dy * dy)
        if fillets[f, FL_RAD] <= d <= fillets[f, FL_R_MAX] and _angle_in(
                math.atan2(dy, dx), fillets[f, FL_A_LO], fillets[f, FL_A_HI]):
            return True
    return False


@njit(cache=True)
def boundary_edges(drivable: np.ndarray, fillets: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The edges of the drivable area that :func:`footprint_boundary_distance` measures to.

    Args:
        drivable: ``[N_DA]`` drivable-area scalars.
        fillets: ``[8, N_FL_COLS]`` curb arcs.

    Returns:
        ``(ring_lo [4], ring_hi [4], edges [8, 4])``: the angular ranges [rad] of the outer
        ring edge between the fillets of consecutive arms, and the arm edges from each
        fillet's tangent point to the arm end as segments ``(x0, y0, x1, y1)`` [m].
    """
    half = drivable[DA_HALF_ROAD]
    x_end = drivable[DA_X_END]
    ring_lo = np.empty(N_ARMS)
    ring_hi = np.empty(N_ARMS)
    for k in range(N_ARMS):
        entry = 2 * k
        exit_next = 2 * ((k + 1) % N_ARMS) + 1
        ring_lo[k] = math.atan2(fillets[entry, FL_CY], fillets[entry, FL_CX])
        ring_hi[k] = math.atan2(fillets[exit_next, FL_CY], fillets[exit_next, FL_CX])
    edges = np.empty((fillets.shape[0], 4))
    for f in range(fillets.shape[0]):
        alpha = fillets[f, FL_ARM] * 0.5 * math.pi
        side = fillets[f, FL_SIDE]
        c = math.cos(alpha)
        s = math.sin(alpha)
        lx0 = fillets[f, FL_CX] * c + fillets[f, FL_CY] * s
        edges[f, 0] = lx0 * c - side * half * s
        edges[f, 1] = lx0 * s + side * half * c
        edges[f, 2] = x_end * c - side * half * s
        edges[f, 3] = x_end * s + side * half * c
    return ring_lo, ring_hi, edges


@njit(cache=True)
def footprint_boundary_distance(drivable: np.ndarray, fillets: np.ndarray, x: float, y: float,
                                psi: float, length: float, width: float) -> float:
    """C2B distance: smallest distance from a vehicle footprint to the drivable boundary.

    Exact for a footprint on the drivable area: the island and the curb fillets are discs
    of obstacle (exact rectangle-to-disc distance); the arm edges and the ring's outer edge
    are flat or concave seen from the road, where the nearest footprint point is a corner.
    Returns 0 when any part of the footprint is off the drivable area. For many vehicles,
    :func:`footprint_boundary_distance_to` with the :func:`boundary_edges` computed once.

    Args:
        drivable: ``[N_DA]`` drivable-area scalars.
        fillets: ``[8, N_FL_COLS]`` curb arcs.
        x: centre x [m].
        y: centre y [m].
        psi: heading [rad].
        length: footprint length [m].
        width: footprint width [m].

    Returns:
        Distance [m], >= 0.
    """
    ring_lo, ring_hi, edges = boundary_edges(drivable, fillets)
    return footprint_boundary_distance_to(drivable, fillets, ring_lo, ring_hi, edges, x, y,
                                          psi, length, width)


@njit(cache=True)
def footprint_boundary_distance_to(drivable: np.ndarray, fillets: np.ndarray,
                                   ring_lo: np.ndarray, ring_hi: np.ndarray,
                                   edges: np.ndarray, x: float, y: float, psi: float,
                                   length: float, width: float) -> float:
    """:func:`footprint_boundary_distance` with the :func:`boundary_edges` given [m]."""
    corners = np.empty((4, 2))
    rect_corners(x, y, psi, length, width, corners)
    for q in range(4):
        if not point_drivable(drivable, fillets, corners[q, 0], corners[q, 1]):
            return 0.0
    best = point_rect_distance(0.0, 0.0, x, y, psi, length, width) - drivable[DA_R_ISLAND]
    half_diag = 0.5 * math.sqrt(length * length + width * width)
    for f in range(fillets.shape[0]):
        cx = fillets[f, FL_CX]
        cy = fillets[f, FL_CY]
        # No point of the footprint is nearer the disc than this: skip far fillets.
        if math.sqrt((x - cx) ** 2 + (y - cy) ** 2) - half_diag - fillets[f, FL_RAD] >= best:
            continue
        best = min(best, point_rect_distance(cx, cy, x, y, psi, length, width)
                   - fillets[f, FL_RAD])
    if best <= 0.0:
        return 0.0
    r_out = drivable[DA_R_OUTER]
    # Edges farther from the centre than the best so far plus the footprint's reach cannot
    # be nearer any corner.
    near = np.empty(fillets.shape[0], dtype=np.bool_)
    for f in range(fillets.shape[0]):
        near[f] = point_segment_distance(x, y, edges[f, 0], edges[f, 1], edges[f, 2],
                                         edges[f, 3]) - half_diag < best
    for q in range(4):
        px = corners[q, 0]
        py = corners[q, 1]
        theta = math.atan2(py, px)
        r = math.sqrt(px * px + py * py)
        for k in range(N_ARMS):
            if _angle_in(theta, ring_lo[k], ring_hi[k]):
                best = min(best, abs(r_out - r))
        for f in range(fillets.shape[0]):
            if near[f]:
                best = min(best, point_segment_distance(px, py, edges[f, 0], edges[f, 1],
                                                        edges[f, 2], edges[f, 3]))
    return max(best, 0.0)
