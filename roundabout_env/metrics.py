"""Episode metrics computed from an :class:`~roundabout_env.records.EpisodeLog`.

Every function takes the time-major log (arrays ``[T, V]``, see ``records.py``) and returns
plain numbers or ``[V]`` arrays indexed by vehicle slot; :func:`summarize` gathers them into
one JSON-ready dict. Conventions:

* A slot is *active* at a record where ``status == ACTIVE``. Speed and trajectory deviation
  are averaged over active records.
* Geometric metrics (PET, distances, TTC) use the *present* records (the slot's footprint is
  on the road; ``presence.present_mask``), and collisions are the pairs of
  ``presence.collision_pairs``.
* The post-encroachment time (PET) conflicts come from ``pet.pet_events``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from roundabout_env.geometry import wrap_pi
from roundabout_env.pet import PetEvent, pet_events, pet_violation_rate
from roundabout_env.presence import collision_pairs, present_mask
from roundabout_env.records import EpisodeLog
from roundabout_env.shapes import rect_distance
from roundabout_env.state import ACTIVE, EXITED

PAIR_TYPES = ("C2C", "C2H", "H2H")
"""Collision pair types: CAV-CAV, CAV-HDV, HDV-HDV."""


def _pair_type(is_cav: np.ndarray, a: int, b: int) -> str:
    return PAIR_TYPES[2 - int(is_cav[a] != 0) - int(is_cav[b] != 0)]


def collisions(log: EpisodeLog) -> dict[str, int | bool]:
    """Collision events by pair type (see :func:`collision_pairs`).

    Returns:
        ``{"C2C": n, "C2H": n, "H2H": n, "total": n, "cav_collision": bool}``; each pair is
        counted once, ``cav_collision`` is whether any collision involves a CAV.
    """
    counts: dict[str, int | bool] = dict.fromkeys(PAIR_TYPES, 0)
    pairs = collision_pairs(log)
    for a, b, _ in pairs:
        counts[_pair_type(log.is_cav, a, b)] += 1
    counts["total"] = len(pairs)
    counts["cav_collision"] = bool(counts["C2C"] or counts["C2H"])
    return counts


@njit(cache=True)
def _min_distance_kernel(x: np.ndarray, y: np.ndarray, psi: np.ndarray, present: np.ndarray,
                         length: float, width: float) -> np.ndarray:
    n_t, n_v = x.shape
    best = np.full(n_v, np.inf)
    diag = math.sqrt(length * length + width * width)
    for k in range(n_t):
        for a in range(n_v):
            if not present[k, a]:
                continue
            for b in range(a + 1, n_v):
                if not present[k, b]:
                    continue
                lower = math.hypot(x[k, b] - x[k, a], y[k, b] - y[k, a]) - diag
                if lower >= best[a] and lower >= best[b]:
                    continue
                d = rect_distance(x[k, a], y[k, a], psi[k, a], x[k, b], y[k, b], psi[k, b],
                                  length, width)
                best[a] = min(best[a], d)
                best[b] = min(best[b], d)
    return best


def min_distance(log: EpisodeLog) -> tuple[float, np.ndarray]:
    """Least exact footprint distance (``shapes.rect_distance``) over pairs and records.

    Only records where both slots are present count; 0 means the footprints overlapped.

    Returns:
        ``(overall [m], per_vehicle [V] [m])``: the minimum over all pairs, and for each
        slot the minimum over its partners; ``inf`` when never on the road with another.
    """
    per = _min_distance_kernel(log.x, log.y, log.psi, present_mask(log), log.length,
                               log.width)
    return float(per.min()) if per.size else math.inf, per


@njit(cache=True)
def _ttc_kernel(x: np.ndarray, y: np.ndarray, psi: np.ndarray, v: np.ndarray,
                present: np.ndarray, length: float, width: float,
                max_heading_diff: float) -> np.ndarray:
    n_t, n_v = x.shape
    best = np.full(n_v, np.inf)
    for k in range(n_t):
        for i in range(n_v):
            if not present[k, i]:
                continue
            for j in range(n_v):
                if j == i or not present[k, j]:
                    continue
                dpsi = wrap_pi(psi[k, j] - psi[k, i])
                closing = (v[k, i] - v[k, j]) * math.cos(0.5 * dpsi)
                if abs(dpsi) >= max_heading_diff or closing <= 0.0:
                    continue
                mean = psi[k, i] + 0.5 * dpsi
                dx = x[k, j] - x[k, i]
                dy = y[k, j] - y[k, i]
                lon = dx * math.cos(mean) + dy * math.sin(mean)
                lat = -dx * math.sin(mean) + dy * math.cos(mean)
                if lon > 0.0 and abs(lat) < width:
                    gap = max(math.hypot(dx, dy) - length, 0.0)
                    best[i] = min(best[i], gap / closing)
    return best


def ttc(log: EpisodeLog, max_heading_diff: float = math.radians(30.0)) -> np.ndarray:
    """Least time-to-collision of each slot as a follower [s].

    At every record where both are present, ``j`` is a leader of follower ``i`` when their
    headings differ by less than ``max_heading_diff`` and, in the frame of their mean
    heading (the chord direction for two vehicles on one circle, so ring lanes work too),
    ``j``'s centre is ahead of ``i``'s and laterally within one vehicle width. If the
    follower is closing, ``closing = (v_i - v_j) * cos(dpsi / 2) > 0``, then
    ``ttc = max(d - length, 0) / closing`` with ``d`` the centre distance.

    Returns:
        ``[V]`` minimum over records and leaders, ``inf`` if the slot never closes in.
    """
    return _ttc_kernel(log.x, log.y, log.psi, log.v, present_mask(log), log.length,
                       log.width, max_heading_diff)


def _active_mean(values: np.ndarray, active: np.ndarray) -> np.ndarray:
    n = active.sum(axis=0)
    total = np.where(active, values, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def trajectory_deviation(log: EpisodeLog) -> tuple[np.ndarray, np.ndarray]:
    """Lateral offset ``|e|`` from the reference centreline over each slot's active records.

    Returns:
        ``(mean [V] [m], max [V] [m])``, ``nan`` for a slot never active.
    """
    active = log.status == ACTIVE
    dev = np.abs(log.e)
    peak = np.where(active, dev, -np.inf).max(axis=0, initial=-np.inf)
    return _active_mean(dev, active), np.where(active.any(axis=0), peak, np.nan)


def average_speed(log: EpisodeLog) -> np.ndarray:
    """``[V]`` mean speed over each slot's active records [m/s], ``nan`` if never active."""
    return _active_mean(log.v, log.status == ACTIVE)


def completion(log: EpisodeLog) -> np.ndarray:
    """``[V]`` bool: the slot has exited the road (status ``EXITED`` at the last record)."""
    return log.status[-1] == EXITED


def travel_time(log: EpisodeLog) -> np.ndarray:
    """``[V]`` ``exit_time - spawn_time`` of the slots that exited [s], ``nan`` otherwise."""
    return np.where(completion(log), log.exit_time - log.spawn_time, np.nan)


def path_length(log: EpisodeLog) -> np.ndarray:
    """``[V]`` distance each slot's centre covered on the road [m].

    The sum of the straight-line steps between consecutive records at which the slot is
    present (so its waiting time before entering adds nothing).
    """
    present = present_mask(log)
    both = present[1:] & present[:-1]
    steps = np.hypot(np.diff(log.x, axis=0), np.diff(log.y, axis=0))
    return np.where(both, steps, 0.0).sum(axis=0)


def _num(value: float) -> float | None:
    """A JSON number: a python float, ``None`` when undefined (nan) or infinite."""
    value = float(value)
    return value if math.isfinite(value) else None


def _mean(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return _num(finite.mean()) if finite.size else None


def _pet_block(events: list[PetEvent], threshold: float) -> dict[str, Any]:
    viol = pet_violation_rate(events, threshold)
    return {"events": viol.events, "violations": viol.violations,
            "violation_rate": _num(viol.rate),
            "min_pet": _num(min((e.pet for e in events), default=math.nan))}


def summarize(log: EpisodeLog, pet_threshold: float = 1.0,
              free_speed: float | None = None) -> dict[str, Any]:
    """All episode metrics as a JSON-ready dict (python scalars, lists and dicts only).

    Args:
        log: the episode's records.
        pet_threshold: PET below which a conflict is a violation [s].
        free_speed: the CAVs' free-flow speed (``DynamicsConfig.v_des``) [m/s], for
            ``free_flow_time``; ``None`` leaves it ``None``.

    Undefined or infinite values (no event, nobody exited, never closing in) are ``None``.
    Means over vehicles take each slot once (its own mean over its active records) and
    skip slots that never entered the road; shares count the slots that entered it.

    Keys: ``scenario``, ``duration`` [s], ``n_vehicles`` and ``n_cavs`` (slots that entered),
    ``collisions`` (``{"C2C", "C2H", "H2H", "total"}``), ``cav_collision``, ``pet_cav``
    (events involving a CAV) and ``pet_all`` (each ``{"events", "violations",
    "violation_rate", "min_pet" [s]}``), ``pet_threshold`` [s], ``min_distance`` [m],
    ``cav_avg_speed`` and ``hdv_avg_speed`` [m/s], ``cav_mean_deviation`` [m],
    ``cav_exit_share`` and ``exit_share`` [-], ``n_exited`` (slots that left at their exit),
    ``mean_travel_time`` and ``cav_mean_travel_time`` [s] (over the slots that exited), and
    ``per_cav``: one dict per CAV slot that entered, sorted by agent index, with ``agent``,
    ``slot``, ``avg_speed``, ``mean_deviation``, ``max_deviation``, ``exited``,
    ``travel_time`` [s], ``min_ttc`` [s], ``min_distance`` [m], ``path_length`` [m]
    (:func:`path_length`) and ``free_flow_time`` [s]: ``path_length / free_speed`` of a CAV
    that exited, the time its route would take at the free-flow speed throughout.
    """
    col = collisions(log)
    cav = log.is_cav != 0
    events = pet_events(log)
    cav_events = [e for e in events if cav[e.first] or cav[e.second]]
    entered = present_mask(log).any(axis=0)
    md, md_per = min_distance(log)
    speed = average_speed(log)
    dev_mean, dev_max = trajectory_deviation(log)
    done = completion(log)
    travel = travel_time(log)
    ttc_min = ttc(log)
    length = path_length(log)
    free = (np.where(done, length / free_speed, np.nan) if free_speed is not None
            else np.full(length.shape, np.nan))
    cavs = np.flatnonzero(cav & entered)
    hdvs = np.flatnonzero(~cav & entered)
    all_in = np.flatnonzero(entered)
    per_cav = [{"agent": int(log.agent[v]), "slot": int(v), "avg_speed": _num(speed[v]),
                "mean_deviation": _num(dev_mean[v]), "max_deviation": _num(dev_max[v]),
                "exited": bool(done[v]), "travel_time": _num(travel[v]),
                "min_ttc": _num(ttc_min[v]), "min_distance": _num(md_per[v]),
                "path_length": _num(length[v]), "free_flow_time": _num(free[v])}
               for v in sorted(cavs, key=lambda v: (int(log.agent[v]), int(v)))]
    return {
        "scenario": log.scenario,
        "duration": float(log.t[-1] - log.t[0]),
        "n_vehicles": int(all_in.size),
        "n_cavs": int(cavs.size),
        "collisions": {k: int(col[k]) for k in (*PAIR_TYPES, "total")},
        "cav_collision": bool(col["cav_collision"]),
        "pet_threshold": float(pet_threshold),
        "pet_cav": _pet_block(cav_events, pet_threshold),
        "pet_all": _pet_block(events, pet_threshold),
        "min_distance": _num(md),
        "cav_avg_speed": _mean(speed[cavs]),
        "hdv_avg_speed": _mean(speed[hdvs]),
        "cav_mean_deviation": _mean(dev_mean[cavs]),
        "cav_exit_share": _num(done[cavs].mean()) if cavs.size else None,
        "exit_share": _num(done[all_in].mean()) if all_in.size else None,
        "n_exited": int(done[all_in].sum()),
        "mean_travel_time": _mean(travel[all_in]),
        "cav_mean_travel_time": _mean(travel[cavs]),
        "per_cav": per_cav,
    }
