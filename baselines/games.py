"""Shared payoff evaluation of the game-theoretic baselines (Nash, Stackelberg).

The game at one decision: the players are the live CAVs; each chooses one discrete action
(:mod:`roundabout_env.actions`) and holds it over a short horizon (``GameConfig.horizon``
steps of ``dt``, default 10 x 0.2 s = 2 s). The payoff of player ``i`` for a joint choice is

``u_i(a) = sum_{k=1..H} gamma^(k-1) (k_s Q_safety_i(k) + k_c Q_comfort_i(k)
+ k_e (Q_eff_i(k) + Q_lane_i(k)))``

from a rollout of the world with the simulator's own :func:`roundabout_env.dynamics.
step_kernel` (HDVs by the noise-free driver model, as in the safety module's nominal
prediction; CAVs hold their actions with the lane keeper steering). The per-step components
are the shared reward kernel's (``rewards.components_kernel``: ``Q_safety``, ``Q_eff``,
``Q_comfort``, ``Q_lane``, with ``params.paper_reward`` weights); ``(k_s, k_c, k_e)`` are the
player's driving-style weights (:data:`STYLE_WEIGHTS`, all 1 for ``"normal"``, which gives
the shared reward unchanged). The game is non-cooperative: each player scores its own
components (``Q_self`` of the paper's reward, without the ``lambda`` mixing).

Crashes are terminal in the payoff too: a player that collides or leaves the road in the
rollout keeps ``-k_s terminal_penalty`` for every remaining step of the horizon. The shared
per-step reward charges the penalty once and nothing after a vehicle has left the world,
which in a rollout made an early crash cheaper than a risky manoeuvre that survives (measured
in a Case 2 merge: crashing at step 6 scored -15.3, braking in front of the circulating HDV
-29.5). Hang et al. treat collision avoidance as a hard constraint of the decision; this
keeps a crash worse than any surviving outcome (a survivor's per-step safety cost stays far
below the penalty) without leaving the shared reward terms.

Pair risks inside ``Q_safety``: at each rollout step, for every pair of a player with another
active vehicle, the pair's risk is the instantaneous term of ``Q_cc`` / ``Q_ch`` (``w1
r_inst`` with the pair's adaptive ``d_safe``, the parallel-lane one when
``SafetyConfig.parallel_lane_d_safe`` is set, the shared functions of
:mod:`roundabout_env.safety.risk` on the exact footprint distance). The temporal term
``R_T`` of :func:`roundabout_env.safety.assess` (a nested nominal prediction from each
state) and the HDV collision probability ``C_ih`` are not evaluated: the rollout itself is
the look-ahead, summed over the horizon, and the issue specifies HDVs predicted by nominal
IDM. A pair whose centres are farther apart than the footprint diagonal plus
``FAR_RATIO * d_safe`` gets ``r_inst`` of the lower bound ``centre distance - diagonal``
instead of the exact distance (``r_inst`` is then below ``2 exp(1 - FAR_RATIO) = 1.8e-3``).
``phi_c2b`` (eq. dc2b) is computed for the players with the shared boundary distance.

Evaluation in batch: one jitted loop over the joint profiles calls the kernels (the step as
:func:`roundabout_env.dynamics.step_kernel_into`, with one set of work arrays for the whole
batch, as the safety prediction does). The full joint table needs ``prod_i n_i`` rollouts
(``n_i`` the player's candidate actions: lane-change actions the env's action mask refuses
are dropped, which leaves 5 actions off the ring and 10 on it). Measured on this shared
2-core machine (``scripts/bench_games.py``, 2026-12-14, one core, before the shared work
arrays): one 10-step rollout of a Case 2 world (8 vehicles) costs a median
105-113 microseconds at load average ~5 and up to 0.5 ms at load ~11, so the full table of
4 CAVs takes 625 rollouts when all are on entry lanes (0.07-0.10 s measured, 0.27-0.41 s
under the heavier load) and up to ``10^4`` when all are on the ring. Above
``GameConfig.max_full_profiles`` profiles the table is therefore built by the
individual-plus-pairwise decomposition

``u_i(a) ~ u_i(a_i, nom_{-i}) + sum_{j != i} [u_i(a_i, a_j, nom_{-ij}) - u_i(a_i, nom_{-i})]``

from ``sum_{i<j} n_i n_j`` pair rollouts (the single-player values are the pair rollouts
with ``a_j = nom_j``), where ``nom_j`` is CAV ``j``'s nominal action: the rule-based
reference's (:class:`baselines.idm.IdmPlanner`) decision, held. The decomposition is exact
for two players and whenever interactions are pairwise additive; it misses three-way
effects (e.g. an HDV reacting to two CAVs at once). ``max_full_profiles`` is a config field;
its default, 250, keeps the full table for two CAVs and for three with at most 250 profiles;
four CAVs (Case 1 and 2) always use the decomposition, 150 (all on entry lanes) to 600 (all
on the ring) rollouts instead of 625 to ``10^4``.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numba import njit

from baselines.idm import IdmPlanner
from roundabout_env.actions import ACCEL_FRACTIONS, N_ACCEL, continuous_equivalent
from roundabout_env.dynamics import lane_change_mask, step_buffers, step_kernel_into
from roundabout_env.env import Snapshot
from roundabout_env.geometry import boundary_edges, footprint_boundary_distance_to, wrap_pi
from roundabout_env.kernel_params import P_DT, P_LEN, P_VMAX, P_WID
from roundabout_env.rewards import (
    C_COMFORT,
    C_EFF,
    C_LANE,
    C_SAFETY,
    PAIR_C2C,
    PAIR_C2H,
    W_TERMINAL,
    components_kernel,
)
from roundabout_env.safety.params import S_W1_CC, S_W1_CH, nominal_kernel, safety_vector
from roundabout_env.safety.risk import (
    SIDE_NONE,
    c2b_penalty_one,
    instantaneous_risk_one,
    safe_distance_one,
    shared_zones_one,
    side_by_side,
    side_gap_d_safe,
    zone_mask_one,
)
from roundabout_env.shapes import corners_distance, rect_corners
from roundabout_env.state import (
    ACTIVE,
    COLLIDED,
    F_PHI,
    F_PSI,
    F_V,
    F_X,
    F_Y,
    I_IS_CAV,
    I_LANE,
    I_STATUS,
    OFFROAD,
)

FAR_RATIO = 8.0
"""Pairs farther apart than ``diagonal + FAR_RATIO * d_safe`` use a distance lower bound."""

STYLE_WEIGHTS: dict[str, tuple[float, float, float]] = {
    "aggressive": (0.5, 0.5, 2.0),
    "normal": (1.0, 1.0, 1.0),
    "conservative": (2.0, 1.0, 0.5),
}
"""Driving-style weights ``(k_s, k_c, k_e)`` on ``Q_safety``, ``Q_comfort`` and ``Q_eff +
Q_lane``, after Hang et al. (2021), who weigh safety, comfort and efficiency per driving
style; the values are this project's (aggressive drivers weigh efficiency up and safety and
comfort down, conservative ones the reverse), not the paper's."""


@dataclass(frozen=True)
class GameConfig:
    """Payoff evaluation shared by the game planners."""

    horizon: int = 10
    """Steps each action is held in the payoff rollout (``horizon * dt`` = 2 s) [steps]."""
    discount: float = 1.0
    """Per-step discount ``gamma`` of the rollout rewards [-]."""
    max_full_profiles: int = 250
    """Largest number of joint profiles simulated as the full table; above it the table comes
    from the individual-plus-pairwise decomposition (module docstring) [profiles]."""
    max_table_profiles: int = 2_000_000
    """Largest payoff table held in memory. A game with more joint profiles (7 or more CAVs
    on the ring) keeps, per player, only the ``k`` candidate actions of best single-player
    payoff (others nominal; the nominal action always kept), ``k`` the largest with
    ``k^N <= max_table_profiles``; ``last_stats["pruned"]`` says so [profiles]."""
    styles: tuple[str, ...] = ("normal",)
    """Driving style of each CAV, by agent index modulo its length (``cav_k`` gets
    ``styles[k % len(styles)]``); keys of :data:`STYLE_WEIGHTS`."""

    def __post_init__(self) -> None:
        check_int(self, "horizon", 1)
        check_int(self, "max_full_profiles", 1)
        check_int(self, "max_table_profiles", 1)
        if not (isinstance(self.discount, (int, float)) and 0.0 < self.discount <= 1.0):
            raise ValueError(f"invalid config value discount={self.discount!r}: expected a "
                             "number in (0, 1]")
        if not isinstance(self.styles, tuple) or not self.styles or \
                any(s not in STYLE_WEIGHTS for s in self.styles):
            raise ValueError(f"invalid config value styles={self.styles!r}: expected a "
                             f"non-empty tuple of {tuple(STYLE_WEIGHTS)}")


def check_int(obj: object, name: str, low: int) -> None:
    """Check that config field ``name`` of ``obj`` is an integer >= ``low``.

    Raises:
        ValueError: naming the field, its value and what was expected.
    """
    value = getattr(obj, name)
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
        raise ValueError(f"invalid config value {name}={value!r}: expected an integer >= {low}")


def make_config(cls: type, overrides: dict[str, Any]) -> Any:
    """``cls(**overrides)`` with unknown keys rejected by name.

    Raises:
        ValueError: a key that is not a field of ``cls``, listing the known ones.
    """
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys {unknown}; known keys: {sorted(known)}")
    return cls(**overrides)


# ----------------------------------------------------------------------------------------
# Rollout kernel
# ----------------------------------------------------------------------------------------


@njit(cache=True)
def _pair_risks(fs: np.ndarray, ins: np.ndarray, players: np.ndarray, conflicts: np.ndarray,
                sp: np.ndarray, kp: np.ndarray, corners: np.ndarray, have: np.ndarray,
                masks: np.ndarray, pi: np.ndarray, pj: np.ndarray, pq: np.ndarray,
                pk: np.ndarray) -> int:
    """Fill the pair arrays for every (player, other active vehicle) pair; return the count.

    A pair of two players is listed once. ``q = w1 r_inst`` (module docstring).
    """
    n_v = fs.shape[1]
    length = kp[P_LEN]
    width = kp[P_WID]
    diag = math.sqrt(length * length + width * width)
    v_max = kp[P_VMAX]
    for v in range(n_v):
        have[v] = False
        masks[v] = -1
    is_player = np.zeros(n_v, dtype=np.bool_)
    for a in range(players.shape[0]):
        is_player[players[a]] = True
    n_p = 0
    for a in range(players.shape[0]):
        i = players[a]
        if ins[I_STATUS, i] != ACTIVE:
            continue
        for j in range(n_v):
            if j == i or ins[I_STATUS, j] != ACTIVE or (is_player[j] and j < i):
                continue
            if masks[i] < 0:
                masks[i] = zone_mask_one(fs[F_X, i], fs[F_Y, i], conflicts, sp)
            if masks[j] < 0:
                masks[j] = zone_mask_one(fs[F_X, j], fs[F_Y, j], conflicts, sp)
            dv = fs[F_V, i] - fs[F_V, j]
            side = side_by_side(ins, i, j, sp)
            if side != SIDE_NONE:
                ds = side_gap_d_safe(side, fs[F_PHI, i], fs[F_PHI, j], sp)
            else:
                ds = safe_distance_one(dv, wrap_pi(fs[F_PSI, i] - fs[F_PSI, j]),
                                       ins[I_LANE, i] - ins[I_LANE, j],
                                       shared_zones_one(masks[i], masks[j]), sp)
            centre = math.hypot(fs[F_X, i] - fs[F_X, j], fs[F_Y, i] - fs[F_Y, j])
            if centre - diag >= FAR_RATIO * ds:
                d = centre - diag
            else:
                for v in (i, j):
                    if not have[v]:
                        rect_corners(fs[F_X, v], fs[F_Y, v], fs[F_PSI, v], length, width,
                                     corners[v])
                        have[v] = True
                d = corners_distance(corners[i], corners[j])
            c2c = ins[I_IS_CAV, j] == 1
            pi[n_p] = i
            pj[n_p] = j
            pk[n_p] = PAIR_C2C if c2c else PAIR_C2H
            pq[n_p] = (sp[S_W1_CC] if c2c else sp[S_W1_CH]) * instantaneous_risk_one(
                d, ds, dv, v_max)
            n_p += 1
    return n_p


@njit(cache=True)
def rollout_payoffs(fs: np.ndarray, ins: np.ndarray, t0: float, seg: np.ndarray,
                    merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
                    drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
                    kp: np.ndarray, sp: np.ndarray, w: np.ndarray, v_des: float,
                    players: np.ndarray, accel: np.ndarray, lane_change: np.ndarray,
                    base_accel: np.ndarray, base_lc: np.ndarray, horizon: int,
                    discount: float, style: np.ndarray) -> np.ndarray:
    """Payoff of every player for every joint profile (module docstring).

    Args:
        fs: ``[N_FLOAT, V]`` float state now.
        ins: ``[N_INT, V]`` int state now.
        t0: time now [s].
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: kernel vector with the HDV noise off.
        sp: safety vector.
        w: paper reward weights (``PaperRewardConfig.vector``).
        v_des: desired speed [m/s].
        players: ``[N]`` vehicle slots of the players.
        accel: ``[P, N]`` acceleration of each player in each profile [m/s^2].
        lane_change: ``[P, N]`` lane-change request of each player in each profile.
        base_accel: ``[V]`` acceleration of the other CAVs (their nominal action) [m/s^2].
        base_lc: ``[V]`` lane-change request of the other CAVs.
        horizon: number of steps ``H``.
        discount: per-step discount.
        style: ``[N, 3]`` driving-style weights ``(k_s, k_c, k_e)`` of the players.

    Returns:
        ``[P, N]`` float64 payoffs.
    """
    n_v = fs.shape[1]
    n_prof = accel.shape[0]
    n_pl = players.shape[0]
    out = np.zeros((n_prof, n_pl))
    yaw = np.zeros(n_v)
    keep = np.ones(n_v, dtype=np.bool_)
    noise = np.zeros((2, n_v))
    cmd_a = np.empty(n_v)
    cmd_lc = np.empty(n_v, dtype=np.int64)
    corners = np.empty((n_v, 4, 2))
    have = np.zeros(n_v, dtype=np.bool_)
    masks = np.zeros(n_v, dtype=np.int64)
    max_pairs = n_pl * n_v
    pi = np.empty(max_pairs, dtype=np.int64)
    pj = np.empty(max_pairs, dtype=np.int64)
    pq = np.empty(max_pairs)
    pk = np.empty(max_pairs, dtype=np.int64)
    phi = np.zeros(n_v)
    dt = kp[P_DT]
    length = kp[P_LEN]
    width = kp[P_WID]
    ring_lo, ring_hi, edges = boundary_edges(drivable, fillets)
    buffers = step_buffers(n_v, conflicts.shape[0])
    f = np.empty_like(fs)
    i = np.empty_like(ins)
    f_b = np.empty_like(fs)
    i_b = np.empty_like(ins)
    for p in range(n_prof):
        f[:] = fs
        i[:] = ins
        cmd_a[:] = base_accel
        cmd_lc[:] = base_lc
        for a in range(n_pl):
            cmd_a[players[a]] = accel[p, a]
            cmd_lc[players[a]] = lane_change[p, a]
        weight = 1.0
        for k in range(horizon):
            f_b[:] = f
            i_b[:] = i
            step_kernel_into(f, i, t0 + k * dt, seg, merge_theta, diverge_theta, conflicts,
                             drivable, fillets, ring_radius, kp, cmd_a, yaw, cmd_lc, keep,
                             noise, buffers)
            n_p = _pair_risks(f, i, players, conflicts, sp, kp, corners, have, masks, pi, pj,
                              pq, pk)
            for a in range(n_pl):
                v = players[a]
                phi[v] = 0.0
                if i[I_STATUS, v] == ACTIVE:
                    phi[v] = c2b_penalty_one(footprint_boundary_distance_to(
                        drivable, fillets, ring_lo, ring_hi, edges, f[F_X, v], f[F_Y, v],
                        f[F_PSI, v], length, width), sp)
            comps = components_kernel(f_b, i_b, f, i, pi[:n_p], pj[:n_p], pq[:n_p],
                                      pk[:n_p], phi, w, v_des, dt)
            for a in range(n_pl):
                v = players[a]
                out[p, a] += weight * (style[a, 0] * comps[C_SAFETY, v]
                                       + style[a, 1] * comps[C_COMFORT, v]
                                       + style[a, 2] * (comps[C_EFF, v] + comps[C_LANE, v]))
                if i_b[I_STATUS, v] == COLLIDED or i_b[I_STATUS, v] == OFFROAD:
                    out[p, a] -= weight * style[a, 0] * w[W_TERMINAL]
            weight *= discount
    return out


# ----------------------------------------------------------------------------------------
# Games of one decision
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Game:
    """The normal-form game of one decision.

    Attributes:
        agents: ``[N]`` agent ids of the players, in ``snapshot.agents`` order.
        slots: ``[N]`` vehicle slots of the players.
        actions: per player, ``[n_i]`` int64 candidate discrete actions.
        nominal: ``[N]`` index (into ``actions[i]``) of each player's nominal action.
        table: ``[N, n_1, ..., n_N]`` payoffs (``table[i][a]`` = player ``i``'s payoff for
            the profile of action indices ``a``).
        exact: whether the table is fully simulated (else the pairwise decomposition).
        n_rollouts: number of rollouts simulated.
        pruned: whether candidate actions were dropped to fit ``max_table_profiles``.
    """

    agents: tuple[str, ...]
    slots: np.ndarray
    actions: tuple[np.ndarray, ...]
    nominal: np.ndarray
    table: np.ndarray
    exact: bool
    n_rollouts: int
    pruned: bool = False

    def profile_actions(self, profile: tuple[int, ...]) -> dict[str, int]:
        """The env actions of a profile of action indices."""
        return {a: int(self.actions[k][profile[k]]) for k, a in enumerate(self.agents)}


def candidate_actions(snapshot: Snapshot, slots: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each player's candidate discrete actions: those the env's action mask allows.

    A lane change ``LC`` refuses now changes nothing in the step it is requested, so the
    masked actions are dropped rather than evaluated as copies of keep-lane ones (a held
    request could be granted later in the horizon; the game does not consider that).
    """
    params = snapshot.params
    mask = lane_change_mask(snapshot.state.f, snapshot.state.i, slots,
                            params.geometry.ring_radius, params.kernel, N_ACCEL)
    return tuple(np.flatnonzero(mask[k]).astype(np.int64) for k in range(slots.shape[0]))


def _controls_of(action: np.ndarray, a_max: float) -> tuple[np.ndarray, np.ndarray]:
    delta, k = np.divmod(action, N_ACCEL)
    return a_max * np.asarray(ACCEL_FRACTIONS)[k], delta - 1


def _nominal_actions(snapshot: Snapshot, agents: tuple[str, ...],
                     actions: tuple[np.ndarray, ...]) -> np.ndarray:
    """Index of the rule-based reference's action in each candidate set.

    A reference lane change the mask refuses falls back to the same acceleration in lane.
    """
    ref = IdmPlanner().act({}, replace(snapshot, action_type="discrete"))
    out = np.empty(len(agents), dtype=np.int64)
    for k, agent in enumerate(agents):
        a = int(ref[agent])
        hit = np.flatnonzero(actions[k] == a)
        if hit.size == 0:
            hit = np.flatnonzero(actions[k] == N_ACCEL + a % N_ACCEL)
        out[k] = int(hit[0])
    return out


def _style_matrix(agents: tuple[str, ...], styles: tuple[str, ...]) -> np.ndarray:
    out = np.empty((len(agents), 3))
    for k, agent in enumerate(agents):
        index = int(agent.split("_")[1])
        out[k] = STYLE_WEIGHTS[styles[index % len(styles)]]
    return out


class PayoffEvaluator:
    """Builds the :class:`Game` of a snapshot (module docstring)."""

    def __init__(self, config: GameConfig) -> None:
        """Keep the configuration."""
        self.config = config

    def _simulate(self, snapshot: Snapshot, slots: np.ndarray, accel: np.ndarray,
                  lc: np.ndarray, base_accel: np.ndarray, base_lc: np.ndarray,
                  style: np.ndarray) -> np.ndarray:
        params = snapshot.params
        state = snapshot.state
        return rollout_payoffs(state.f, state.i, state.t, *params.geometry.kernel_arrays,
                               nominal_kernel(params), safety_vector(params),
                               params.paper_reward.vector, params.dynamics.v_des, slots,
                               np.ascontiguousarray(accel), np.ascontiguousarray(lc),
                               base_accel, base_lc, self.config.horizon,
                               float(self.config.discount), style)

    def game(self, snapshot: Snapshot) -> Game:
        """The game of the live agents of ``snapshot``.

        Raises:
            ValueError: a snapshot without live agents.
        """
        agents = tuple(snapshot.agents)
        if not agents:
            raise ValueError("the snapshot has no live agent: there is no game to play")
        slots = np.array([snapshot.slot(a) for a in agents], dtype=np.int64)
        actions = candidate_actions(snapshot, slots)
        nominal = _nominal_actions(snapshot, agents, actions)
        style = _style_matrix(agents, self.config.styles)
        a_max = snapshot.params.dynamics.a_max
        n_v = snapshot.state.n
        base_accel = np.zeros(n_v)
        base_lc = np.zeros(n_v, dtype=np.int64)
        for k in range(len(agents)):
            acc, lc = _controls_of(actions[k][nominal[k]:nominal[k] + 1], a_max)
            base_accel[slots[k]] = acc[0]
            base_lc[slots[k]] = lc[0]
        pruned, n_single = False, 0
        if math.prod(a.shape[0] for a in actions) > self.config.max_table_profiles:
            actions, nominal, n_single = self._prune(snapshot, slots, actions, nominal, style,
                                                     base_accel, base_lc)
            pruned = True
        sizes = [a.shape[0] for a in actions]
        n_full = math.prod(sizes)
        if len(agents) <= 2 or n_full <= self.config.max_full_profiles:
            grid = np.array(list(itertools.product(*[range(s) for s in sizes])),
                            dtype=np.int64).reshape(n_full, len(agents))
            acts = np.stack([actions[k][grid[:, k]] for k in range(len(agents))], axis=1)
            accel, lc = _controls_of(acts, a_max)
            pay = self._simulate(snapshot, slots, accel, lc, base_accel, base_lc, style)
            table = np.moveaxis(pay.reshape(*sizes, len(agents)), -1, 0)
            return Game(agents, slots, actions, nominal, np.ascontiguousarray(table), True,
                        n_full + n_single, pruned)
        table, n_sim = self._pairwise(snapshot, slots, actions, nominal, sizes, style,
                                      base_accel, base_lc)
        return Game(agents, slots, actions, nominal, table, False, n_sim + n_single, pruned)

    def _prune(self, snapshot: Snapshot, slots: np.ndarray, actions: tuple[np.ndarray, ...],
               nominal: np.ndarray, style: np.ndarray, base_accel: np.ndarray,
               base_lc: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray, int]:
        """Keep each player's best candidate actions by single-player payoff (config doc)."""
        n = len(actions)
        k_keep = max(1, math.floor(self.config.max_table_profiles ** (1.0 / n) + 1e-9))
        while k_keep > 1 and k_keep ** n > self.config.max_table_profiles:
            k_keep -= 1
        a_max = snapshot.params.dynamics.a_max
        kept, new_nominal, n_sim = [], np.empty(n, dtype=np.int64), 0
        for i in range(n):
            accel, lc = _controls_of(actions[i][:, None], a_max)
            pay = self._simulate(snapshot, slots[i:i + 1], accel, lc, base_accel, base_lc,
                                 style[i:i + 1])[:, 0]
            n_sim += actions[i].shape[0]
            best = [int(x) for x in np.argsort(-pay, kind="stable")[:k_keep]]
            if int(nominal[i]) not in best:
                best[-1] = int(nominal[i])
            best.sort()
            kept.append(actions[i][best])
            new_nominal[i] = best.index(int(nominal[i]))
        return tuple(kept), new_nominal, n_sim

    def _pairwise(self, snapshot: Snapshot, slots: np.ndarray, actions: tuple[np.ndarray, ...],
                  nominal: np.ndarray, sizes: list[int], style: np.ndarray,
                  base_accel: np.ndarray, base_lc: np.ndarray) -> tuple[np.ndarray, int]:
        """Table by the individual-plus-pairwise decomposition (module docstring)."""
        n = len(sizes)
        a_max = snapshot.params.dynamics.a_max
        pair_pay: dict[tuple[int, int], np.ndarray] = {}
        n_sim = 0
        for i, j in itertools.combinations(range(n), 2):
            gi, gj = np.meshgrid(np.arange(sizes[i]), np.arange(sizes[j]), indexing="ij")
            acts = np.stack([actions[i][gi.ravel()], actions[j][gj.ravel()]], axis=1)
            accel, lc = _controls_of(acts, a_max)
            pay = self._simulate(snapshot, slots[[i, j]], accel, lc, base_accel, base_lc,
                                 style[[i, j]])
            pair_pay[i, j] = pay.reshape(sizes[i], sizes[j], 2)
            n_sim += acts.shape[0]
        single = []
        for i in range(n):
            j = 1 if i == 0 else 0
            pay = pair_pay[min(i, j), max(i, j)]
            single.append(pay[:, nominal[j], 0] if i < j else pay[nominal[j], :, 1])
        table = np.zeros((n, *sizes))
        for i in range(n):
            shape = [1] * n
            shape[i] = sizes[i]
            table[i] += single[i].reshape(shape)
            for j in range(n):
                if j == i:
                    continue
                pay = pair_pay[min(i, j), max(i, j)]
                own = pay[:, :, 0] if i < j else pay[:, :, 1].T  # [n_i, n_j]
                term = own - single[i][:, None]
                shape = [1] * n
                shape[i] = sizes[i]
                shape[j] = sizes[j]
                table[i] += (term if i < j else term.T).reshape(shape)
        return table, n_sim


class GamePlanner:
    """Shared shell of the game planners: build the game, solve it, return the actions.

    Subclasses set ``name`` and implement :meth:`solve`. With ``action_type="continuous"``
    the chosen discrete action is returned as its continuous equivalent
    (:func:`roundabout_env.actions.continuous_equivalent`): the same acceleration and
    lane-change request, with the heading rate the lane keeper would command now.
    """

    name = "game"

    def __init__(self, config: GameConfig) -> None:
        """Keep the configuration; :meth:`reset` seeds the generator."""
        self.config = config
        self.evaluator = PayoffEvaluator(config)
        self.last_stats: dict[str, float] = {}
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int | None = None) -> None:
        """Seed the generator of the randomised parts (best-response restarts)."""
        self._rng = np.random.default_rng(seed)
        self.last_stats = {}

    def solve(self, game: Game) -> tuple[tuple[int, ...], dict[str, float]]:
        """The chosen profile of action indices and its statistics."""
        raise NotImplementedError

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """One action per live agent of ``snapshot``."""
        start = time.perf_counter()
        if not snapshot.agents:
            self.last_stats = {"wall_time_s": time.perf_counter() - start, "n_players": 0.0}
            return {}
        game = self.evaluator.game(snapshot)
        t_eval = time.perf_counter() - start
        profile, stats = self.solve(game)
        chosen = game.profile_actions(profile)
        if snapshot.action_type == "continuous":
            out: dict[str, Any] = {
                a: continuous_equivalent(snapshot.state, snapshot.params, snapshot.slot(a), act)
                for a, act in chosen.items()}
        else:
            out = dict(chosen)
        self.last_stats = {"wall_time_s": time.perf_counter() - start, "eval_time_s": t_eval,
                           "n_players": float(len(game.agents)),
                           "n_rollouts": float(game.n_rollouts),
                           "n_profiles": float(game.table[0].size),
                           "exact_table": float(game.exact), "pruned": float(game.pruned),
                           **stats}
        return out
