"""Per-step trajectory log of every vehicle slot, the input of all episode metrics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roundabout_env.config import Params
from roundabout_env.dynamics import vehicle_seg
from roundabout_env.state import (
    F_ACCEL,
    F_E,
    F_EXIT_TIME,
    F_PSI,
    F_SPAWN_TIME,
    F_V,
    F_X,
    F_Y,
    F_YAW_RATE,
    I_AGENT,
    I_ARM_IN,
    I_ARM_OUT,
    I_IS_CAV,
    I_LANE,
    I_LC_RESULT,
    I_PARTNER,
    I_STAGE,
    I_STATUS,
    WorldState,
)

_FLOAT_ROWS = {"x": F_X, "y": F_Y, "psi": F_PSI, "v": F_V, "e": F_E, "accel": F_ACCEL,
               "yaw_rate": F_YAW_RATE}
_INT_ROWS = {"status": I_STATUS, "stage": I_STAGE, "lane": I_LANE, "lc": I_LC_RESULT,
             "partner": I_PARTNER}


@dataclass
class EpisodeLog:
    """Trajectories of one episode, time-major.

    Attributes:
        t: ``[T]`` time of each record [s].
        x, y: ``[T, V]`` centre position [m].
        psi: ``[T, V]`` heading [rad].
        v: ``[T, V]`` speed [m/s].
        e: ``[T, V]`` lateral offset from the lane centreline (the reference path) [m].
        accel: ``[T, V]`` acceleration applied in the step that led here [m/s^2].
        yaw_rate: ``[T, V]`` relative heading rate applied in that step [rad/s].
        status: ``[T, V]`` ``state.WAITING ... OFFROAD``.
        stage: ``[T, V]`` route stage (``geometry.ENTRY_LINE ... EXIT_LINE``).
        lane: ``[T, V]`` lane of the current segment.
        seg: ``[T, V]`` segment id.
        lc: ``[T, V]`` lane change in the step that led here: 1 granted, -1 refused, 0 none.
        partner: ``[T, V]`` collision partner slot, -1 if none.
        is_cav, agent, arm_in, arm_out: ``[V]`` per-slot constants.
        spawn_time, exit_time: ``[V]`` [s] (``exit_time`` nan if still in the world).
        length, width: footprint [m].
        dt: time step [s].
        scenario: scenario name.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    v: np.ndarray
    e: np.ndarray
    accel: np.ndarray
    yaw_rate: np.ndarray
    status: np.ndarray
    stage: np.ndarray
    lane: np.ndarray
    seg: np.ndarray
    lc: np.ndarray
    partner: np.ndarray
    is_cav: np.ndarray
    agent: np.ndarray
    arm_in: np.ndarray
    arm_out: np.ndarray
    spawn_time: np.ndarray
    exit_time: np.ndarray
    length: float
    width: float
    dt: float
    scenario: str = ""

    @property
    def n_steps(self) -> int:
        """Number of records ``T``."""
        return self.t.shape[0]

    @property
    def n_vehicles(self) -> int:
        """Number of vehicle slots ``V``."""
        return self.x.shape[1]


@dataclass
class Recorder:
    """Collects one row per state; :meth:`log` turns them into an :class:`EpisodeLog`."""

    params: Params
    _rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    _last: WorldState | None = None

    def add(self, state: WorldState) -> None:
        """Record ``state`` (copies what it needs)."""
        segs = np.array([vehicle_seg(state.i, v) for v in range(state.n)], dtype=np.int64)
        self._rows.append((state.t, state.f.copy(), state.i.copy(), segs))
        self._last = state

    def log(self) -> EpisodeLog:
        """The log of everything recorded so far."""
        if self._last is None:
            raise ValueError("Recorder.log() before any state was added")
        t = np.array([r[0] for r in self._rows])
        f = np.stack([r[1] for r in self._rows])
        i = np.stack([r[2] for r in self._rows])
        last = self._last
        floats = {k: f[:, row, :] for k, row in _FLOAT_ROWS.items()}
        ints = {k: i[:, row, :] for k, row in _INT_ROWS.items()}
        return EpisodeLog(
            t=t, **floats, **ints, seg=np.stack([r[3] for r in self._rows]),
            is_cav=last.i[I_IS_CAV].copy(), agent=last.i[I_AGENT].copy(),
            arm_in=last.i[I_ARM_IN].copy(), arm_out=last.i[I_ARM_OUT].copy(),
            spawn_time=last.f[F_SPAWN_TIME].copy(),
            exit_time=np.where(last.f[F_EXIT_TIME] < 0.0, np.nan, last.f[F_EXIT_TIME]),
            length=self.params.vehicle.length, width=self.params.vehicle.width,
            dt=self.params.dynamics.dt, scenario=self.params.scenario.name)
