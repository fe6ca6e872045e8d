"""A belief over the hidden HDV drivers and exits, from what the CAVs sense (issue #14).

The planners' view (``roundabout_env.boundary``) gives every HDV the population's mean
driver and a guessed exit. :class:`DriverBelief` keeps, per HDV, what the CAVs can infer
beyond that, and the MCTS samples it in its rollouts (``MctsConfig.belief``):

* **Driver**: ``n_particles`` drivers per HDV, drawn when the HDV is first seen from the
  simulator's own population sampler (``scenarios.set_route``: type, desired speed, critical
  gap, time headway, reaction time and failure modes, at ``HdvConfig``'s shares and rates),
  weighted by how well each explains the accelerations seen since: after every step of
  ``dt``, each particle's noise-free acceleration (one ``step_kernel`` step of the previous
  view with that driver, ``particle_accels``) against the acceleration the HDV showed, with
  the world's noise scale (``sigma_accel`` times the lane and exit multipliers); the
  likelihood is ``floor + (1 - floor) exp(-z^2 / 2)``, so no particle dies of one surprise
  (an unmodelled lane change, a gap decision the view's guessed exit got wrong). Particles
  are not resampled (importance weights over the prior draws).
* **Exit**: a distribution over the four exit arms, recomputed at every decision from what
  is seen now: the population's turn shares (``scenarios.turn_shares``, relative to the entry
  arm), zero for the exits already passed, the lane (on an entry lane, the right lane for
  turns 1-2 and the left for 3-4; on the ring, an outer-lane car turning 3-4 with the
  population's ``exit_lane_change_prob``, an inner-lane car turning 1-2 with
  :attr:`BeliefConfig.lane_mismatch`), and the indicator (a car showing it leaves at the
  next exit; one not showing it leaves there with the odds of a driver who does not use it,
  ``1 - indicator_reliability``). A car on its exit arc is known to leave there.

Rollouts draw one particle and one exit per HDV (``sample``); the tree's nodes and the
safety validation keep the view's mean driver and guessed exit (a node is validated once
and reused by every later iteration, so a sampled driver there would decide its safety by
one draw). The belief's draws come from its own generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from planners.rollout import (
    D_ARM_OUT,
    D_CRIT_GAP,
    D_HEADWAY,
    D_REACTION,
    D_TRAITS,
    D_TYPE,
    D_V0,
    apply_draws,
    no_draws,
    nominal_step,
)
from roundabout_env.boundary import exits_ahead
from roundabout_env.config import Params
from roundabout_env.geometry import ENTRY_ARC, ENTRY_LINE, EXIT_ARC, N_ARMS, RING
from roundabout_env.hdv import noise_scales
from roundabout_env.kernel_params import P_SIG_A
from roundabout_env.scenarios import draw_route, set_route, turn_shares
from roundabout_env.state import (
    ACTIVE,
    F_ACCEL,
    F_CRIT_GAP,
    F_HEADWAY,
    F_REACTION,
    F_V0,
    F_X,
    F_Y,
    I_ARM_IN,
    I_DRIVER_TYPE,
    I_IS_CAV,
    I_LANE,
    I_STAGE,
    I_STATUS,
    I_TRAITS,
    WorldState,
)

SIGMA_FLOOR = 0.05
"""Least acceleration noise scale of the likelihood, for a world without noise [m/s^2]."""


@dataclass(frozen=True)
class BeliefConfig:
    """Parameters of :class:`DriverBelief`."""

    n_particles: int = 32
    """Driver particles per HDV [-]."""
    floor: float = 0.1
    """Floor of the per-step acceleration likelihood, relative to its peak [-]."""
    lane_mismatch: float = 0.02
    """Likelihood of an inner-lane ring car turning right or straight on [-]."""

    def __post_init__(self) -> None:
        """Validate the fields (``ValueError`` naming the field)."""
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        if not 0.0 < self.floor <= 1.0:
            raise ValueError(f"floor must be in (0, 1], got {self.floor}")
        if not 0.0 <= self.lane_mismatch <= 1.0:
            raise ValueError(f"lane_mismatch must be in [0, 1], got {self.lane_mismatch}")


@njit(cache=True)
def particle_accels(f: np.ndarray, i: np.ndarray, t: float, particles: np.ndarray,
                    seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
                    conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                    ring_radius: np.ndarray, kp_nominal: np.ndarray,
                    levels: np.ndarray) -> np.ndarray:
    """``[K, V]`` each vehicle's noise-free acceleration over one step, per driver particle.

    Args:
        f: ``[N_FLOAT, V]`` float state (the view at ``t``; not modified).
        i: ``[N_INT, V]`` int state.
        t: time [s].
        particles: ``[K, N_DRAWN, V]`` driver draws (exits kept: ``D_ARM_OUT < 0``).
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp_nominal: kernel parameters with the noise off.
        levels: ``[5]`` acceleration levels [m/s^2] (the CAVs hold zero).

    Returns:
        ``[K, V]`` ``F_ACCEL`` after the step of particle ``k``'s world [m/s^2].
    """
    n_k = particles.shape[0]
    n_v = f.shape[1]
    out = np.empty((n_k, n_v))
    idle = np.full(n_v, -1, dtype=np.int64)
    none = np.zeros(0, dtype=np.int64)
    for k in range(n_k):
        fk = f.copy()
        ik = i.copy()
        apply_draws(fk, ik, particles[k], diverge_theta, ring_radius)
        nominal_step(fk, ik, t, idle, none, none, seg, merge_theta, diverge_theta, conflicts,
                     drivable, fillets, ring_radius, kp_nominal, levels)
        out[k] = fk[F_ACCEL]
    return out


@njit(cache=True)
def accel_scales(f: np.ndarray, i: np.ndarray, kp: np.ndarray) -> np.ndarray:
    """``[V]`` the world's acceleration noise scale of each vehicle at its pose [m/s^2]."""
    out = np.empty(f.shape[1])
    for v in range(f.shape[1]):
        ma, _ = noise_scales(i[I_LANE, v], f[F_X, v], f[F_Y, v], kp)
        out[v] = max(SIGMA_FLOOR, kp[P_SIG_A] * ma)
    return out


class DriverBelief:
    """Per-HDV driver particles and exit distribution for one episode (module docstring)."""

    def __init__(self, config: BeliefConfig, n_vehicles: int, rng: np.random.Generator) -> None:
        """An empty belief for ``n_vehicles`` slots.

        Args:
            config: belief parameters.
            n_vehicles: vehicle slots ``V`` of the world.
            rng: the belief's generator (prior draws and samples).
        """
        self.config = config
        self.rng = rng
        k = config.n_particles
        self.particles = no_draws(k, n_vehicles)
        """``[K, N_DRAWN, V]`` driver particles (exit rows ``-1``)."""
        self.log_weights = np.zeros((n_vehicles, k))
        """``[V, K]`` log weights, the largest 0 per slot [-]."""
        self.known = np.zeros(n_vehicles, dtype=bool)
        """``[V]`` slots whose particles are drawn."""
        self.exit_probs = np.zeros((n_vehicles, N_ARMS))
        """``[V, 4]`` exit arm probabilities of the HDVs before their exit arc (else 0)."""
        self._prev: WorldState | None = None

    @property
    def last_t(self) -> float | None:
        """Time of the view last taken in [s]; ``None`` before the first."""
        return None if self._prev is None else self._prev.t

    def update(self, view: WorldState, showing: np.ndarray, params: Params,
               kp_nominal: np.ndarray, levels: np.ndarray) -> None:
        """Take in the view of the current step.

        An HDV seen for the first time, or in a slot that was not active at the last view (a
        slot the world gave to a new vehicle), gets fresh prior particles.

        Args:
            view: the planners' view (``Snapshot.state``).
            showing: ``[V]`` bool the indicators (``Snapshot.indicators``).
            params: world parameters (``HdvConfig``: the population model).
            kp_nominal: kernel parameters with the noise off.
            levels: ``[5]`` acceleration levels [m/s^2].
        """
        hdv = (view.i[I_IS_CAV] == 0) & (view.i[I_STATUS] == ACTIVE)
        prev = self._prev
        dt = params.dynamics.dt
        if prev is not None and abs(view.t - prev.t - dt) < 1e-9:
            self._weigh(prev, view, hdv, params, kp_nominal, levels)
        new = ~self.known if prev is None else ~self.known | (prev.i[I_STATUS] != ACTIVE)
        for v in np.flatnonzero(hdv & new):  # first seen, or a slot given to a new vehicle
            self._draw_prior(view, int(v), params)
        self.exit_probs = self._exit_probs(view, showing, hdv, params)
        self._prev = view

    def sample(self, n: int, view: WorldState) -> np.ndarray:
        """``[n, N_DRAWN, V]`` driver draws for ``n`` rollouts: a particle and an exit per HDV.

        Args:
            n: rollouts.
            view: the view the belief last took in (the search's root).
        """
        out = no_draws(n, view.n)
        hdv = np.flatnonzero((view.i[I_IS_CAV] == 0) & (view.i[I_STATUS] == ACTIVE)
                             & self.known)
        if hdv.size == 0:
            return out
        w = np.exp(self.log_weights[hdv])
        idx = _categorical(self.rng, w / w.sum(axis=1, keepdims=True), n)
        out[:, :, hdv] = self.particles[idx, :, hdv[None, :]].transpose(0, 2, 1)
        probs = self.exit_probs[hdv]
        before_exit = probs.sum(axis=1) > 0
        arms = _categorical(self.rng, np.where(before_exit[:, None], probs, 1.0 / N_ARMS), n)
        out[:, D_ARM_OUT, hdv] = np.where(before_exit[None, :], arms, -1)
        return out

    def _draw_prior(self, view: WorldState, v: int, params: Params) -> None:
        k = self.config.n_particles
        scratch = WorldState.empty(k)
        arm = int(view.i[I_ARM_IN, v])
        for p in range(k):
            set_route(scratch, p, arm, draw_route(self.rng, params.scenario), False, self.rng,
                      params)
        part = self.particles
        part[:, D_V0, v] = scratch.f[F_V0]
        part[:, D_CRIT_GAP, v] = scratch.f[F_CRIT_GAP]
        part[:, D_HEADWAY, v] = scratch.f[F_HEADWAY]
        part[:, D_REACTION, v] = scratch.f[F_REACTION]
        part[:, D_TYPE, v] = scratch.i[I_DRIVER_TYPE]
        part[:, D_TRAITS, v] = scratch.i[I_TRAITS]
        self.log_weights[v] = 0.0
        self.known[v] = True

    def _weigh(self, prev: WorldState, view: WorldState, hdv: np.ndarray, params: Params,
               kp_nominal: np.ndarray, levels: np.ndarray) -> None:
        seen = np.flatnonzero(hdv & self.known & (prev.i[I_STATUS] == ACTIVE))
        if seen.size == 0:
            return
        geo = params.geometry.kernel_arrays
        pred = particle_accels(prev.f, prev.i, prev.t, self.particles, *geo, kp_nominal,
                               levels)
        sigma = accel_scales(prev.f, prev.i, params.kernel)
        z = (view.f[F_ACCEL, seen][None, :] - pred[:, seen]) / sigma[seen][None, :]
        floor = self.config.floor
        lik = floor + (1.0 - floor) * np.exp(-0.5 * z * z)
        logw = self.log_weights[seen] + np.log(lik).T
        self.log_weights[seen] = logw - logw.max(axis=1, keepdims=True)

    def _exit_probs(self, view: WorldState, showing: np.ndarray, hdv: np.ndarray,
                    params: Params) -> np.ndarray:
        out = np.zeros((view.n, N_ARMS))
        slots = np.flatnonzero(hdv & (view.i[I_STAGE] < EXIT_ARC))
        if slots.size == 0:
            return out
        arms = np.arange(N_ARMS)
        arm_in = view.i[I_ARM_IN, slots]
        turn = _turn(arms[None, :], arm_in[:, None])
        nxt = exits_ahead(view, params, slots)[:, 0]
        not_passed = turn >= _turn(nxt, arm_in)[:, None]
        p = np.where(not_passed, turn_shares(params.scenario)[turn - 1], 0.0)
        lane = view.i[I_LANE, slots][:, None]
        stage = view.i[I_STAGE, slots][:, None]
        right = turn <= 2
        on_entry = (stage == ENTRY_LINE) | (stage == ENTRY_ARC)
        on_ring = stage == RING
        match = right == (lane == 1)
        ring_lik = np.where(right, self.config.lane_mismatch,
                            params.hdv.exit_lane_change_prob)
        p = p * np.where(match, 1.0, np.where(on_entry, 0.0, np.where(on_ring, ring_lik, 1.0)))
        is_next = arms[None, :] == nxt[:, None]
        shows = showing[slots][:, None]
        reliability = params.observation.indicator_reliability
        p = p * np.where(shows, is_next, np.where(is_next, 1.0 - reliability, 1.0))
        total = p.sum(axis=1, keepdims=True)
        fallback = np.where(shows, is_next, not_passed).astype(float)
        p = np.where(total > 0, p, fallback)
        out[slots] = p / p.sum(axis=1, keepdims=True)
        return out


def _turn(arm_out: np.ndarray, arm_in: np.ndarray) -> np.ndarray:
    """The turn (1 right .. 4 U-turn) from ``arm_in`` to ``arm_out`` (``scenarios.set_route``)."""
    return (arm_out - arm_in - 1) % N_ARMS + 1


def _categorical(rng: np.random.Generator, probs: np.ndarray, n: int) -> np.ndarray:
    """``[n, m]`` draws of ``m`` categorical distributions ``probs [m, k]`` (rows sum to 1)."""
    cum = np.cumsum(probs, axis=1)
    u = rng.random((n, probs.shape[0], 1)) * cum[None, :, -1:]
    return np.minimum((u >= cum[None, :, :]).sum(axis=2), probs.shape[1] - 1)
