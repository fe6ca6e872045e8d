"""World state: a struct of arrays over vehicles.

The state packs its per-vehicle fields into two contiguous matrices, ``f`` (float64
``[N_FLOAT, V]``) and ``i`` (int64 ``[N_INT, V]``); every field is a named row view, shape
``[V]``. Copying a state is two ``ndarray.copy()`` calls, and the numba kernels take the two
matrices directly. No object exists per vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Float rows.
F_S = 0  # arc length on the current segment [m]
F_E = 1  # lateral offset from the lane centreline, + right [m]
F_PHI = 2  # heading relative to the lane tangent, + right [rad]
F_V = 3  # speed [m/s]
F_X = 4  # world x of the centre [m]
F_Y = 5  # world y of the centre [m]
F_PSI = 6  # world heading, counter-clockwise from +x [rad]
F_RING_EXIT_S = 7  # arc length on the ring lane where the route leaves it [m]
F_V0 = 8  # driver's desired speed (HDV) [m/s]
F_CRIT_GAP = 9  # driver's critical gap (HDV) [s]
F_ACCEL = 10  # acceleration applied in the last step [m/s^2]
F_YAW_RATE = 11  # relative heading rate applied in the last step [rad/s]
F_SPAWN_TIME = 12  # time at which the vehicle enters the world [s]
F_EXIT_TIME = 13  # time at which it left (exit, collision, off-road); -1 until then [s]
F_ODOMETER = 14  # distance driven along its lanes [m]
F_HEADWAY = 15  # driver's IDM safe time headway (HDV) [s]
F_REACTION = 16  # driver's reaction time to a conflicting vehicle (HDV) [s]
F_COMMIT_AGE = 17  # time since it committed at its current yield point, 0 if not [s]
N_FLOAT = 18

# Int rows.
I_STAGE = 0  # geometry.ENTRY_LINE ... EXIT_LINE
I_ARM_IN = 1  # entry arm
I_ARM_OUT = 2  # exit arm
I_LANE = 3  # lane of the current segment (0 left/inner, 1 right/outer)
I_PLAN_LANE = 4  # lane the route leaves the ring from
I_IS_CAV = 5  # 1 CAV, 0 HDV
I_STATUS = 6  # WAITING, ACTIVE, EXITED, COLLIDED, OFFROAD
I_COMMITTED = 7  # 1 once past the yield point of the current conflict
I_PARTNER = 8  # vehicle index of the collision partner, -1 if none
I_LC_RESULT = 9  # last step's lane change: 0 none, 1 granted, -1 refused
I_AGENT = 10  # agent index of a CAV (cav_<n>), -1 for HDVs
I_DRIVER_TYPE = 11  # DRIVER_CAUTIOUS, DRIVER_NORMAL, DRIVER_AGGRESSIVE (HDV), -1 for CAVs
I_TRAITS = 12  # bit set of the driver's failure modes (TRAIT_*), 0 for CAVs
N_INT = 13

WAITING = 0
ACTIVE = 1
EXITED = 2
COLLIDED = 3
OFFROAD = 4
STATUS_NAMES = ("waiting", "active", "exited", "collided", "offroad")

DRIVER_CAUTIOUS = 0
DRIVER_NORMAL = 1
DRIVER_AGGRESSIVE = 2
DRIVER_TYPE_NAMES = ("cautious", "normal", "aggressive")

TRAIT_FORCED_ENTRY = 1  # enters on gaps below the critical headway, without a clearing margin
TRAIT_CARELESS_LC = 2  # changes lane on the ring without checking the rear gap
TRAIT_SKIP_EXIT_LC = 4  # skips its planned move to the outer lane and cuts across it to exit

FLOAT_FIELDS = ("s", "e", "phi", "v", "x", "y", "psi", "ring_exit_s", "v0", "crit_gap", "accel",
                "yaw_rate", "spawn_time", "exit_time", "odometer", "headway", "reaction",
                "commit_age")
INT_FIELDS = ("stage", "arm_in", "arm_out", "lane", "plan_lane", "is_cav", "status",
              "committed", "partner", "lc_result", "agent", "driver_type", "traits")


@dataclass(eq=False)
class WorldState:
    """Joint state of every vehicle slot at one time.

    Attributes:
        f: ``[N_FLOAT, V]`` float64 fields (see the ``F_*`` rows).
        i: ``[N_INT, V]`` int64 fields (see the ``I_*`` rows).
        t: simulation time [s].
        steps: number of steps taken since reset.
    """

    f: np.ndarray
    i: np.ndarray
    t: float = 0.0
    steps: int = 0

    @classmethod
    def empty(cls, n_vehicles: int) -> WorldState:
        """A state with ``n_vehicles`` slots, all waiting."""
        f = np.zeros((N_FLOAT, n_vehicles))
        f[F_EXIT_TIME] = -1.0
        i = np.zeros((N_INT, n_vehicles), dtype=np.int64)
        i[I_PARTNER] = -1
        i[I_AGENT] = -1
        i[I_DRIVER_TYPE] = -1
        return cls(f, i)

    @property
    def n(self) -> int:
        """Number of vehicle slots ``V``."""
        return self.f.shape[1]

    def copy(self) -> WorldState:
        """An independent copy (two array copies)."""
        return WorldState(self.f.copy(), self.i.copy(), self.t, self.steps)

    def frozen(self) -> WorldState:
        """A read-only copy, safe to hand to planners."""
        out = self.copy()
        out.f.setflags(write=False)
        out.i.setflags(write=False)
        return out

    @property
    def active(self) -> np.ndarray:
        """``[V]`` bool: vehicles currently in the world."""
        return self.i[I_STATUS] == ACTIVE

    def field(self, name: str) -> np.ndarray:
        """The ``[V]`` row of a named field (a view)."""
        if name in FLOAT_FIELDS:
            return self.f[FLOAT_FIELDS.index(name)]
        if name in INT_FIELDS:
            return self.i[INT_FIELDS.index(name)]
        raise KeyError(f"unknown state field {name!r}; known: {FLOAT_FIELDS + INT_FIELDS}")

    def polar(self) -> tuple[np.ndarray, np.ndarray]:
        """The paper's ``(r [m], theta [rad] in [0, 2 pi))`` of every slot, each ``[V]``."""
        x = self.f[F_X]
        y = self.f[F_Y]
        return np.hypot(x, y), np.arctan2(y, x) % (2 * np.pi)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WorldState):
            return NotImplemented
        return (self.t == other.t and self.steps == other.steps
                and np.array_equal(self.f, other.f)
                and np.array_equal(self.i, other.i))
