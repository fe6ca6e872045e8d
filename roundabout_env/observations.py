"""Per-agent observation vectors and their bounds.

Layout of one observation (float32, ``N_EGO + K * N_NB`` entries, ``K = n_neighbors``):

Ego, ``N_EGO = 27`` entries:

====  ==========================  ===============  ================================
idx   feature                     bounds           meaning
====  ==========================  ===============  ================================
0     ``r / 100``                 [0, 1.5]         paper's radial position [m]
1-2   ``cos theta, sin theta``    [-1, 1]          paper's angular position
3     ``v / v_max``               [0, 1]           speed
4     ``phi / pi``                [-1, 1]          heading relative to the lane, + right
5     ``l``                       [0, 1]           lane (0 inner/left, 1 outer/right)
6-7   ``x / 100, y / 100``        [-1.5, 1.5]      position [m]
8-9   ``cos psi, sin psi``        [-1, 1]          world heading
10    ``e / lane_width``          [-2, 2]          lateral offset from the lane centre
11-15 stage one-hot               [0, 1]           entry line, entry arc, ring, exit arc,
                                                   exit line
16-19 entry arm one-hot           [0, 1]
20-23 exit arm one-hot            [0, 1]
24    remaining route / 100       [0, 5]           distance left along the route [m]
25    yield line distance / 50    [0, 2]           centre to the end of the entry lane
                                                   (0 once past it) [m]
26    committed                   [0, 1]           past the yield point
====  ==========================  ===============  ================================

Then ``K`` neighbour blocks of ``N_NB = 10`` entries, nearest first, vehicles within
``radius`` only (missing neighbours are all zeros):

====  ==========================  ===============
idx   feature                     bounds
====  ==========================  ===============
0     present                     [0, 1]
1     is CAV                      [0, 1]
2-3   ``dx, dy`` in the ego frame [-1, 1]  (divided by ``radius``)
      (x forward, y left)
4-5   ``dvx, dvy`` in the ego     [-1, 1]  (divided by ``2 v_max``)
      frame
6-7   ``cos, sin`` of the         [-1, 1]
      relative heading
8     on the ring                 [0, 1]
9     lane                        [0, 1]
====  ==========================  ===============

The ego's yield line distance is saturated at 100 m (entry lanes are about 52 m long) and
nothing else needs clipping: every bound holds while the vehicle is in the world (the map ends
103 m from the centre; a vehicle whose centre leaves its carriageway, 1.5 lane widths from
its lane centre at most, is off the road and terminated; the route left is at most one lap
plus an entry and an exit, under 300 m).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from roundabout_env.geometry import ENTRY_LINE, RING, SEG_LEN, seg_of
from roundabout_env.routes import MAX_PIECES, PC_CUM, PC_S0, PC_S1, route_pieces
from roundabout_env.state import (
    ACTIVE,
    F_E,
    F_PHI,
    F_PSI,
    F_RING_EXIT_S,
    F_S,
    F_V,
    F_X,
    F_Y,
    I_ARM_IN,
    I_ARM_OUT,
    I_COMMITTED,
    I_IS_CAV,
    I_LANE,
    I_STAGE,
    I_STATUS,
)

N_EGO = 27
N_NB = 10


def observation_bounds(n_neighbors: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds ``[N_EGO + K * N_NB]`` float32 of the layout above."""
    lo_ego = np.array([0, -1, -1, 0, -1, 0, -1.5, -1.5, -1, -1, -2] + [0] * 13 + [0, 0, 0],
                      dtype=np.float32)
    hi_ego = np.array([1.5, 1, 1, 1, 1, 1, 1.5, 1.5, 1, 1, 2] + [1] * 13 + [5, 2, 1],
                      dtype=np.float32)
    lo_nb = np.array([0, 0, -1, -1, -1, -1, -1, -1, 0, 0], dtype=np.float32)
    hi_nb = np.array([1] * N_NB, dtype=np.float32)
    return (np.concatenate([lo_ego] + [lo_nb] * n_neighbors),
            np.concatenate([hi_ego] + [hi_nb] * n_neighbors))


@njit(cache=True)
def observe(fs: np.ndarray, ins: np.ndarray, slots: np.ndarray, seg: np.ndarray,
            merge_theta: np.ndarray, diverge_theta: np.ndarray, ring_radius: np.ndarray,
            v_max: float, lane_width: float, radius: float, n_neighbors: int) -> np.ndarray:
    """Observations ``[len(slots), N_EGO + K * N_NB]`` float32 of the given vehicle slots.

    Args:
        fs: ``[N_FLOAT, V]`` float state.
        ins: ``[N_INT, V]`` int state.
        slots: ``[A]`` slots to observe (the agents' vehicles).
        seg: segment table.
        merge_theta: ``[4, 2]`` merge angles [rad].
        diverge_theta: ``[4, 2]`` diverge angles [rad].
        ring_radius: ``[2]`` ring lane radii [m].
        v_max: speed bound [m/s].
        lane_width: lane width [m].
        radius: observation radius [m].
        n_neighbors: ``K``.
    """
    n_v = fs.shape[1]
    out = np.zeros((slots.shape[0], N_EGO + n_neighbors * N_NB), dtype=np.float32)
    pieces = np.empty((MAX_PIECES, 4))
    dist = np.empty(n_v)
    for a in range(slots.shape[0]):
        v = slots[a]
        x = fs[F_X, v]
        y = fs[F_Y, v]
        psi = fs[F_PSI, v]
        stage = ins[I_STAGE, v]
        o = out[a]
        o[0] = math.sqrt(x * x + y * y) / 100.0
        theta = math.atan2(y, x)
        o[1] = math.cos(theta)
        o[2] = math.sin(theta)
        o[3] = fs[F_V, v] / v_max
        o[4] = fs[F_PHI, v] / math.pi
        o[5] = ins[I_LANE, v]
        o[6] = x / 100.0
        o[7] = y / 100.0
        o[8] = math.cos(psi)
        o[9] = math.sin(psi)
        o[10] = fs[F_E, v] / lane_width
        o[11 + stage] = 1.0
        o[16 + ins[I_ARM_IN, v]] = 1.0
        o[20 + ins[I_ARM_OUT, v]] = 1.0
        n = route_pieces(seg, merge_theta, diverge_theta, ring_radius, stage, ins[I_ARM_IN, v],
                         ins[I_ARM_OUT, v], ins[I_LANE, v], fs[F_S, v], fs[F_RING_EXIT_S, v],
                         pieces)
        o[24] = (pieces[n - 1, PC_CUM] + pieces[n - 1, PC_S1] - pieces[n - 1, PC_S0]) / 100.0
        if stage == ENTRY_LINE:
            left = seg[seg_of(ENTRY_LINE, ins[I_ARM_IN, v], ins[I_LANE, v]), SEG_LEN] - fs[F_S, v]
            o[25] = min(left, 100.0) / 50.0
        o[26] = ins[I_COMMITTED, v]
        if n_neighbors == 0:
            continue
        for j in range(n_v):
            dist[j] = math.inf
            if j != v and ins[I_STATUS, j] == ACTIVE:
                d = math.sqrt((fs[F_X, j] - x) ** 2 + (fs[F_Y, j] - y) ** 2)
                if d <= radius:
                    dist[j] = d
        order = np.argsort(dist)
        c = math.cos(psi)
        s = math.sin(psi)
        vx = fs[F_V, v] * c
        vy = fs[F_V, v] * s
        for k in range(min(n_neighbors, n_v)):
            j = order[k]
            if dist[j] == math.inf:
                break
            b = N_EGO + k * N_NB
            dx = fs[F_X, j] - x
            dy = fs[F_Y, j] - y
            pj = fs[F_PSI, j]
            dvx = fs[F_V, j] * math.cos(pj) - vx
            dvy = fs[F_V, j] * math.sin(pj) - vy
            o[b] = 1.0
            o[b + 1] = ins[I_IS_CAV, j]
            o[b + 2] = (dx * c + dy * s) / radius
            o[b + 3] = (-dx * s + dy * c) / radius
            o[b + 4] = (dvx * c + dvy * s) / (2.0 * v_max)
            o[b + 5] = (-dvx * s + dvy * c) / (2.0 * v_max)
            o[b + 6] = math.cos(pj - psi)
            o[b + 7] = math.sin(pj - psi)
            o[b + 8] = 1.0 if ins[I_STAGE, j] == RING else 0.0
            o[b + 9] = ins[I_LANE, j]
    return out
