"""The information boundary: what a planner may know of the world.

A planner knows what the CAVs can sense and share, never the simulator's hidden driver
parameters or its random state. :func:`planner_view` makes the planners' copy of the world
from the true one (the env's :meth:`~roundabout_env.env.RoundaboutParallelEnv.snapshot`
calls it; ``ObservationConfig.planner_view``):

* ``"sensed"`` (default): every vehicle's pose, speed, lane, segment, stage, entry arm,
  type, status and last motion, and whether it has committed to a gap (it is moving into the
  conflict area), as sensors see them; a lane change is seen once it is granted (the car
  moves), a refused request is not (it was only the driver's wish). CAVs are connected and
  share everything (routes, lane plans, arrival times). Of an HDV the view keeps none of its
  driver's internals: its desired speed, critical gap, time headway and reaction time are
  the population means of ``HdvConfig`` over the driver types (:func:`population_means`),
  its type is normal and it has no failure mode, and its exit and lane plan are the planners'
  guess from what the car shows (:func:`guessed_exits`): the exit it is on once it leaves
  the ring, else the next exit when its indicator is on, else, on the ring, the exit after
  that, and on an entry lane the straight-on exit from the right lane and the left turn from
  the left lane; it is assumed to leave from the lane it is in. HDVs not yet in the world
  are absent (no arrival time, no route).
* ``"oracle"``: the true world, for the ablation that measures what privileged knowledge is
  worth (benchmark experiment ``information``). Never the default.

The indicator (:func:`indicators`): an HDV whose driver uses it shows it while its route
leaves the ring at the next exit ahead; whether a driver uses it is drawn once per vehicle
slot with probability ``ObservationConfig.indicator_reliability`` from the episode's
``SENSOR`` stream (:mod:`roundabout_env.streams`), so the world's own stream is untouched.
Drivers who do not use it never show it (no false signals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roundabout_env.config import Params
from roundabout_env.geometry import ENTRY_ARC, ENTRY_LINE, EXIT_ARC, RING
from roundabout_env.routes import ring_exit_arc_length
from roundabout_env.state import (
    ACTIVE,
    DRIVER_NORMAL,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_RING_EXIT_S,
    F_S,
    F_SPAWN_TIME,
    F_V0,
    I_ARM_IN,
    I_ARM_OUT,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PLAN_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    WAITING,
    WorldState,
)


def indicator_users(n_slots: int, params: Params, rng: np.random.Generator) -> np.ndarray:
    """``[V]`` bool: which vehicle slots' drivers use their indicator.

    Args:
        n_slots: number of vehicle slots ``V``.
        params: world parameters (``observation.indicator_reliability`` [-]).
        rng: the episode's ``SENSOR`` generator.
    """
    return rng.random(n_slots) < params.observation.indicator_reliability


@dataclass(frozen=True)
class PopulationDriver:
    """The HDV population's mean driver: what a planner assumes of an unknown HDV.

    Attributes:
        v0: mean desired speed over the driver types [m/s].
        crit_gap: mean critical gap over the driver types [s].
        headway: mean IDM time headway over the driver types [s].
        reaction: mean reaction time [s].
    """

    v0: float
    crit_gap: float
    headway: float
    reaction: float


def population_means(params: Params) -> PopulationDriver:
    """The HDV population's mean driver (``HdvConfig`` means over the driver-type shares).

    The mean driver is of the normal type and has no failure mode.
    """
    h = params.hdv
    shares = np.asarray(h.type_shares)
    return PopulationDriver(
        v0=h.v0_mean * float(shares @ np.asarray(h.type_v0_factor)),
        crit_gap=0.5 * (h.crit_gap_min + h.crit_gap_max)
        + float(shares @ np.asarray(h.type_crit_gap_shift)),
        headway=h.time_headway * float(shares @ np.asarray(h.type_headway_factor)),
        reaction=0.5 * (h.reaction_time_min + h.reaction_time_max) + h.reaction_delay)


def exits_ahead(world: WorldState, params: Params, slots: np.ndarray) -> np.ndarray:
    """``[len(slots), 4]`` the exit arms in the order each vehicle meets them on its lane.

    For a vehicle on an entry lane, ahead of the point where its lane merges into the ring;
    on the ring, ahead of its ring angle.
    """
    geo = params.geometry
    lane = world.i[I_LANE, slots]
    on_ring = world.i[I_STAGE, slots] == RING
    theta = np.where(on_ring, world.f[F_S, slots] / geo.ring_radius[lane],
                     geo.merge_theta[world.i[I_ARM_IN, slots], lane])
    ahead = (geo.diverge_theta[:, lane].T - theta[:, None]) % (2.0 * np.pi)
    return np.argsort(ahead, axis=1)


def indicators(world: WorldState, params: Params, users: np.ndarray) -> np.ndarray:
    """``[V]`` bool: the HDVs showing that they leave the ring at the next exit ahead.

    Args:
        world: the true world.
        params: world parameters.
        users: ``[V]`` bool :func:`indicator_users` of the episode.
    """
    out = np.zeros(world.n, dtype=bool)
    stage = world.i[I_STAGE]
    slots = np.flatnonzero((world.i[I_STATUS] == ACTIVE) & (world.i[I_IS_CAV] == 0) & users
                           & (stage <= RING))
    if slots.size:
        out[slots] = world.i[I_ARM_OUT, slots] == exits_ahead(world, params, slots)[:, 0]
    return out


def guessed_exits(world: WorldState, params: Params, showing: np.ndarray,
                  slots: np.ndarray) -> np.ndarray:
    """``[len(slots)]`` the planners' guess of the exit arm of each HDV in ``slots``.

    Args:
        world: the world (only what sensors see of it is read: stage, lane, position,
            entry arm, and the exit arm of a vehicle already on its exit).
        params: world parameters.
        showing: ``[V]`` bool :func:`indicators`.
        slots: ``[n]`` int64 HDV slots.
    """
    stage = world.i[I_STAGE, slots]
    ahead = exits_ahead(world, params, slots)
    on_entry = (stage == ENTRY_LINE) | (stage == ENTRY_ARC)
    entry_guess = np.where(world.i[I_LANE, slots] == 1, ahead[:, 1], ahead[:, 2])
    unsignalled = np.where(on_entry, entry_guess, ahead[:, 1])
    guess = np.where(showing[slots], ahead[:, 0], unsignalled)
    return np.where(stage >= EXIT_ARC, world.i[I_ARM_OUT, slots], guess)


def sensed_state(world: WorldState, params: Params, showing: np.ndarray) -> WorldState:
    """The planners' copy of ``world`` under the ``"sensed"`` view (module docstring).

    Args:
        world: the true world.
        params: world parameters.
        showing: ``[V]`` bool :func:`indicators` of ``world``.

    Returns:
        A read-only :class:`WorldState`: CAV slots as they are; HDV slots with the driver's
        internals replaced; HDVs still waiting to arrive blanked (all zeros, ``WAITING``,
        arrival time ``inf``).
    """
    out = world.copy()
    hdv = out.i[I_IS_CAV] == 0
    waiting = np.flatnonzero(hdv & (out.i[I_STATUS] == WAITING))
    out.f[:, waiting] = 0.0
    out.f[F_SPAWN_TIME, waiting] = np.inf
    out.i[:, waiting] = 0
    out.i[I_STATUS, waiting] = WAITING
    seen = np.flatnonzero(hdv & (out.i[I_STATUS] != WAITING))
    mean = population_means(params)
    out.f[F_V0, seen] = mean.v0
    out.f[F_CRIT_GAP, seen] = mean.crit_gap
    out.f[F_HEADWAY, seen] = mean.headway
    out.f[F_REACTION, seen] = mean.reaction
    out.i[I_DRIVER_TYPE, seen] = DRIVER_NORMAL
    out.i[I_TRAITS, seen] = 0
    exits = guessed_exits(world, params, showing, seen)
    out.i[I_ARM_OUT, seen] = exits
    lane = out.i[I_LANE, seen]
    out.i[I_PLAN_LANE, seen] = lane
    refused = seen[out.i[I_LC_RESULT, seen] < 0]
    out.i[I_LC_RESULT, refused] = 0
    ring = out.i[I_STAGE, seen] == RING
    geo = params.geometry
    ring_exit = np.zeros(seen.size)
    for k in np.flatnonzero(ring):
        radius = geo.ring_radius[lane[k]]
        ring_exit[k] = ring_exit_arc_length(out.f[F_S, seen[k]] / radius, radius,
                                            geo.diverge_theta[exits[k], lane[k]])
    out.f[F_RING_EXIT_S, seen] = ring_exit
    out.f.setflags(write=False)
    out.i.setflags(write=False)
    return out


def planner_view(world: WorldState, params: Params, showing: np.ndarray) -> WorldState:
    """The world as the planners see it, by ``params.observation.planner_view``.

    Args:
        world: the true world.
        params: world parameters.
        showing: ``[V]`` bool :func:`indicators` of ``world``.

    Returns:
        A read-only :class:`WorldState`: :func:`sensed_state` (``"sensed"``) or a frozen
        copy of ``world`` (``"oracle"``).
    """
    if params.observation.planner_view == "oracle":
        return world.frozen()
    return sensed_state(world, params, showing)
