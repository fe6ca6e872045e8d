"""A vehicle's path ahead as a short list of segment pieces, and distances along it.

A route is (entry arm, exit arm, lane plan). Ahead of a vehicle its path is at most five
pieces: the rest of its current segment and the segments its route takes next. Each piece
is a row ``(segment id, s_from, s_to, distance from the vehicle to s_from)``; ring pieces use
the vehicle's unwrapped arc length, and points on a ring lane are matched modulo its
circumference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from roundabout_env.geometry import (
    ENTRY_ARC,
    ENTRY_LINE,
    EXIT_ARC,
    EXIT_LINE,
    RING,
    SEG_LEN,
    TWO_PI,
    mod_positive,
    seg_of,
)

MAX_PIECES = 5
PC_SEG = 0
PC_S0 = 1
PC_S1 = 2
PC_CUM = 3


@njit(cache=True)
def ring_exit_arc_length(theta: float, radius: float, diverge_theta: float) -> float:
    """Unwrapped ring arc length where a vehicle at angle ``theta`` next meets its diverge.

    Args:
        theta: current (unwrapped) ring angle [rad].
        radius: ring lane radius [m].
        diverge_theta: angle of the exit arc's start, in ``[0, 2 pi)`` [rad].

    Returns:
        ``radius * (theta + ((diverge_theta - theta) mod 2 pi))`` [m].
    """
    return radius * (theta + mod_positive(diverge_theta - theta, TWO_PI))


@njit(cache=True, inline="always")
def _put(out: np.ndarray, n: int, sid: int, s0: float, s1: float, cum: float) -> float:
    """Write piece ``n``; returns the distance to the start of the next one [m]."""
    out[n, PC_SEG] = sid
    out[n, PC_S0] = s0
    out[n, PC_S1] = s1
    out[n, PC_CUM] = cum
    return cum + s1 - s0


@njit(cache=True, inline="always")
def route_pieces(seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
                 ring_radius: np.ndarray, stage: int, arm_in: int, arm_out: int, lane: int,
                 s: float, ring_exit_s: float, out: np.ndarray) -> int:
    """Fill ``out[:n]`` with the pieces of the path ahead; returns ``n``.

    Before the ring, the ring piece is in the entry lane's ring lane (the lane plan's lane
    change, if any, happens later). ``out`` is ``[MAX_PIECES, 4]``.
    """
    n = 0
    cum = 0.0
    if stage == ENTRY_LINE:
        sid = seg_of(ENTRY_LINE, arm_in, lane)
        cum = _put(out, n, sid, s, seg[sid, SEG_LEN], cum)
        n += 1
    if stage <= ENTRY_ARC:
        sid = seg_of(ENTRY_ARC, arm_in, lane)
        cum = _put(out, n, sid, s if stage == ENTRY_ARC else 0.0, seg[sid, SEG_LEN], cum)
        n += 1
        theta_m = merge_theta[arm_in, lane]
        s_ring = ring_radius[lane] * theta_m
        ring_exit_s = ring_exit_arc_length(theta_m, ring_radius[lane],
                                           diverge_theta[arm_out, lane])
    else:
        s_ring = s
    if stage <= RING:
        cum = _put(out, n, lane, s_ring, ring_exit_s, cum)
        n += 1
    if stage <= EXIT_ARC:
        sid = seg_of(EXIT_ARC, arm_out, lane)
        cum = _put(out, n, sid, s if stage == EXIT_ARC else 0.0, seg[sid, SEG_LEN], cum)
        n += 1
    sid = seg_of(EXIT_LINE, arm_out, lane)
    _put(out, n, sid, s if stage == EXIT_LINE else 0.0, seg[sid, SEG_LEN], cum)
    n += 1
    return n


@njit(cache=True, inline="always")
def piece_distance(pieces: np.ndarray, p: int, sid: int, s: float, ring_radius: np.ndarray,
                   overrun: float) -> float:
    """Distance along the path to the point ``(sid, s)`` if it lies on piece ``p`` [m].

    ``sid`` must be piece ``p``'s segment. Returns ``nan`` if the point is not on the piece,
    except on the first piece, where a point behind is a negative distance (see
    :func:`path_distance`).
    """
    s0 = pieces[p, PC_S0]
    span = pieces[p, PC_S1] - s0
    if sid < 2:
        circ = TWO_PI * ring_radius[sid]
        ahead = mod_positive(s - s0, circ)
        if ahead <= span + overrun:
            return pieces[p, PC_CUM] + ahead
        return ahead - circ if p == 0 else math.nan
    if s0 <= s <= pieces[p, PC_S1]:
        return pieces[p, PC_CUM] + s - s0
    return s - s0 if p == 0 and s < s0 else math.nan


@njit(cache=True, inline="always")
def path_distance(pieces: np.ndarray, n: int, sid: int, s: float,
                  ring_radius: np.ndarray, overrun: float) -> float:
    """Distance along the path ahead to the point ``(sid, s)``; ``nan`` if not on it [m].

    A point behind the vehicle on its own segment is reported as a negative distance (down
    to one circumference on the ring, the whole segment elsewhere), so callers can tell
    "just passed" from "not on my path". Points on a ring piece up to ``overrun`` beyond its
    end (where the route diverges, but the exit arc still overlaps the lane) count as on it.
    """
    for p in range(n):
        if int(pieces[p, PC_SEG]) != sid:
            continue
        d = piece_distance(pieces, p, sid, s, ring_radius, overrun)
        if not math.isnan(d):
            return d
    return math.nan
