"""A safety shield for any planner: the MCTS's expansion check on every proposed action.

:class:`SafetyShield` takes one proposed action per live CAV (from any policy) and the env's
``snapshot()`` (the information boundary: what the CAVs sense and share, never the true
drivers) and returns the actions to execute. The CAVs are taken one after another in slot
order; for CAV ``k`` the shield

1. maps the proposal to its discrete action (continuous ``(a, phi_dot, delta)``: the nearest
   acceleration level and the rounded lane change; the heading rate is not judged, the
   check steers with the lane keeper);
2. validates it as the MCTS validates a child at expansion (``planners.search.expand``):
   one ``nominal_step`` from the snapshot with the final actions of CAVs ``0 .. k-1``, this
   action for ``k`` and the default actions (``state_rules``) for the later CAVs, HDVs on
   their nominal IDM; then the agent's own pairs and C2B distance (``search.assessed_risk``,
   the verdict ``agent_risk`` gives on the full ``assess_kernel``: ``Q_cc <= Q_th_cc``,
   ``Q_ch <= Q_th_ch``, ``d_c2b > c2b_min``) and the yield rule's commitment half (a step
   that commits the CAV to a gap the gap acceptance refuses is unsafe). The MCTS's point of
   no return (``planners.rollout.passes_refused_gap``: a step after which the CAV can no
   longer stop short of a refused yield point) is not applied here; the way-out check
   (``ShieldConfig.recovery_steps``: the default action or full braking held must neither
   crash the CAV nor commit it to a refused gap) covers it. The proposal must also be one
   of the MCTS's candidates (``candidate_count``:
   no lane change ``LC`` refuses, and on an entry or exit arc no acceleration above the
   default one);
3. keeps a proposal that passes, returning the inner planner's action unchanged; else takes
   the first safe candidate in the prior order of ``order_candidates`` centred on the
   proposal (nearest acceleration first, lane changes last), restricted to
   ``candidate_count``'s candidates; when none is safe, the MCTS's own fallback: the least
   risky candidate over ``ShieldConfig.fallback_horizon`` steps with the action held
   (``held_risk``), the first in the MCTS's prior order (the default action first) within
   ``search.FALLBACK_TOLERANCE`` of the least (``least_risky``), so that two stopped cars
   do not hold each other for ever.

The chosen action of CAV ``k`` is fixed for the validation of the later ones: the result is
joint over the CAVs. :class:`ShieldPlanner` wraps any planner of the registry with it
(``planners.make("shield", inner="ppo")`` or ``planners.make("ppo+shield")``), and
``baselines.shielded_env.ShieldedParallelEnv`` wraps the PettingZoo env for training with
the shield in the loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from planners.base import Planner
from planners.registry import is_known, make, names
from planners.rollout import commits_to_refused_gap, nominal_step, state_rules
from planners.search import (
    assessed_risk,
    candidate_count,
    hard_step,
    held_risks,
    least_risky,
    order_candidates,
    step_actions,
)
from planners.tree import N_ACTIONS
from roundabout_env.actions import (
    ACCEL_FRACTIONS,
    N_ACCEL,
    action_space,
    continuous_equivalent,
    validate,
)
from roundabout_env.config import Params
from roundabout_env.env import Snapshot
from roundabout_env.kernel_params import P_DT
from roundabout_env.safety.params import nominal_kernel, safety_vector
from roundabout_env.state import ACTIVE, I_STATUS

R_ACTION, R_REPLACED, R_FORCED = range(3)
"""Rows of :func:`shield_kernel`'s result."""
SAFE_STEP, RISKY_STEP, HARD_STEP = range(3)
"""Verdicts of :func:`passes`."""
BRAKE = N_ACCEL
"""Discrete action of full braking in the lane (``5 (delta + 1) + k``, ``delta = k = 0``)."""


@dataclass(frozen=True)
class ShieldConfig:
    """Parameters of :class:`SafetyShield`."""

    recovery_steps: int = 15
    """Steps of ``dt`` over which a validated action must leave the CAV a way out (its
    default action or full braking held, the other CAVs on their defaults: no crash, no
    forced entry); 0 is the MCTS's one-step check alone. 15 steps (3 s) is about the time
    to stop from 9 m/s at ``a_max`` [-]."""
    fallback_horizon: int = 8
    """Steps of ``dt`` over which the fallback judges each action held
    (``search.held_risk``'s ``d_max``; the MCTS's ``d_max``) [-]."""

    def __post_init__(self) -> None:
        """Validate the fields (``ValueError`` naming the field)."""
        if type(self.recovery_steps) is not int or self.recovery_steps < 0:
            raise ValueError(f"recovery_steps must be an integer >= 0, got "
                             f"{self.recovery_steps!r}")
        if type(self.fallback_horizon) is not int or self.fallback_horizon < 1:
            raise ValueError(f"fallback_horizon must be an integer >= 1, got "
                             f"{self.fallback_horizon!r}")


@dataclass(frozen=True)
class ShieldOutcome:
    """The shield's decision for one step.

    Attributes:
        actions: one action per live agent, in the env's action space: the proposal itself
            where it was kept.
        intervened: the agents whose proposal was replaced.
        forced: the agents for which no candidate was safe (the least risky one was taken,
            which may be the proposal).
    """

    actions: dict[str, Any]
    intervened: frozenset[str]
    forced: frozenset[str]


@njit(cache=True)
def passes(k: int, action: int, path: np.ndarray, f0: np.ndarray, i0: np.ndarray, t: float,
           default: np.ndarray, refused: np.ndarray, slots: np.ndarray, seg: np.ndarray,
           merge_theta: np.ndarray, diverge_theta: np.ndarray, conflicts: np.ndarray,
           drivable: np.ndarray, fillets: np.ndarray, ring_radius: np.ndarray,
           kp: np.ndarray, sp: np.ndarray, horizon: int, levels: np.ndarray,
           fs: np.ndarray, ins: np.ndarray) -> int:
    """The MCTS's expansion check of ``action`` of planned agent ``k``.

    Args:
        k: index of the agent in ``slots``.
        action: its discrete action.
        path: ``[A]`` final actions of agents ``0 .. k-1`` (the rest is ignored).
        f0: ``[N_FLOAT, V]`` float state at ``t``.
        i0: ``[N_INT, V]`` int state at ``t``.
        t: time [s].
        default: ``[V]`` default actions in that state (``state_rules``).
        refused: ``[V]`` yield refusals in that state (``state_rules``).
        slots: ``[A]`` vehicle slots of the planned agents.
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: nominal kernel parameters (HDV noise off).
        sp: safety vector.
        horizon: assessment horizon [steps].
        levels: ``[5]`` acceleration levels [m/s^2].
        fs: ``[N_FLOAT, V]`` scratch, overwritten with the state after the step.
        ins: ``[N_INT, V]`` scratch, overwritten likewise.

    Returns:
        :data:`SAFE_STEP` when it passes; :data:`RISKY_STEP` when only the risk thresholds
        (``Q_cc``, ``Q_ch``, C2B) fail; :data:`HARD_STEP` when the agent crashes, leaves the
        road or commits to a gap the gap acceptance refuses.
    """
    fs[:] = f0
    ins[:] = i0
    nominal_step(fs, ins, t, default, slots, step_actions(path, k, action), seg, merge_theta,
                 diverge_theta, conflicts, drivable, fillets, ring_radius, kp, levels)
    slot = slots[k]
    if hard_step(commits_to_refused_gap(refused[slot], ins, slot), ins[I_STATUS, slot]):
        return HARD_STEP
    safe = assessed_risk(slot, fs, ins, t + kp[P_DT], seg, merge_theta, diverge_theta,
                         conflicts, drivable, fillets, ring_radius, kp, sp, horizon, False)[0]
    return SAFE_STEP if safe else RISKY_STEP


@njit(cache=True)
def recoverable(k: int, fs: np.ndarray, ins: np.ndarray, t: float, slots: np.ndarray,
                seg: np.ndarray, merge_theta: np.ndarray, diverge_theta: np.ndarray,
                conflicts: np.ndarray, drivable: np.ndarray, fillets: np.ndarray,
                ring_radius: np.ndarray, kp: np.ndarray, levels: np.ndarray, steps: int,
                fr: np.ndarray, ir: np.ndarray) -> bool:
    """Whether planned agent ``k`` has a way out of the state ``fs, ins`` at ``t``.

    Two continuations are tried, each held for ``steps`` nominal steps with every other CAV
    on its default action: the agent's default action (``state_rules``, recomputed every
    step) and full braking in its lane. The state is recoverable when one of them neither
    crashes the agent or takes it off the road, nor commits it to a gap the gap acceptance
    refuses (the yield rule).

    Args:
        k: index of the agent in ``slots``.
        fs: ``[N_FLOAT, V]`` float state (not modified).
        ins: ``[N_INT, V]`` int state (not modified).
        t: time [s].
        slots: ``[A]`` vehicle slots of the planned agents.
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: nominal kernel parameters (HDV noise off).
        levels: ``[5]`` acceleration levels [m/s^2].
        steps: continuation length [steps].
        fr: ``[N_FLOAT, V]`` scratch.
        ir: ``[N_INT, V]`` scratch.
    """
    slot = slots[k]
    others = np.full(slots.shape[0], -1, dtype=np.int64)
    defaults = np.empty(fs.shape[1], dtype=np.int64)
    refusals = np.empty(fs.shape[1], dtype=np.int64)
    for braking in (False, True):
        fr[:] = fs
        ir[:] = ins
        tt = t
        ok = True
        for _ in range(steps):
            if ir[I_STATUS, slot] != ACTIVE:
                break
            state_rules(fr, ir, seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                        ring_radius, kp, levels, defaults, refusals)
            action = BRAKE if braking else defaults[slot]
            nominal_step(fr, ir, tt, defaults, slots, step_actions(others, k, action), seg,
                         merge_theta, diverge_theta, conflicts, drivable, fillets, ring_radius,
                         kp, levels)
            tt += kp[P_DT]
            if hard_step(commits_to_refused_gap(refusals[slot], ir, slot), ir[I_STATUS, slot]):
                ok = False
                break
        if ok:
            return True
    return False


@njit(cache=True)
def shield_kernel(f: np.ndarray, i: np.ndarray, t: float, slots: np.ndarray,
                  proposed: np.ndarray, seg: np.ndarray, merge_theta: np.ndarray,
                  diverge_theta: np.ndarray, conflicts: np.ndarray, drivable: np.ndarray,
                  fillets: np.ndarray, ring_radius: np.ndarray, kp: np.ndarray,
                  sp: np.ndarray, horizon: int, levels: np.ndarray, recovery_steps: int,
                  d_max: int) -> np.ndarray:
    """The shielded discrete actions of the planned agents (module docstring).

    Args:
        f: ``[N_FLOAT, V]`` float state at ``t`` (not modified).
        i: ``[N_INT, V]`` int state at ``t`` (not modified).
        t: time [s].
        slots: ``[A]`` vehicle slots of the planned agents, in the order they are shielded.
        proposed: ``[A]`` proposed discrete actions.
        seg: segment table.
        merge_theta: merge angles [rad].
        diverge_theta: diverge angles [rad].
        conflicts: conflict points.
        drivable: drivable-area scalars.
        fillets: curb fillets.
        ring_radius: ring lane radii [m].
        kp: nominal kernel parameters (HDV noise off).
        sp: safety vector.
        horizon: assessment horizon [steps].
        levels: ``[5]`` acceleration levels [m/s^2].
        recovery_steps: continuation length of :func:`recoverable` (0: not checked) [steps].
        d_max: fallback horizon [steps].

    Returns:
        ``[3, A]`` int64: row :data:`R_ACTION` the final action, :data:`R_REPLACED` 1 where it
        differs from the proposal, :data:`R_FORCED` 1 where no candidate was safe.
    """
    n_agents = slots.shape[0]
    n_v = f.shape[1]
    # One-node "tree" (node 0 = the decision state), the layout the search functions take.
    sf = np.empty((1, f.shape[0], n_v))
    si = np.empty((1, i.shape[0], n_v), dtype=np.int64)
    sf[0] = f
    si[0] = i
    st = np.full(1, t)
    default = np.empty((1, n_v), dtype=np.int64)
    refused = np.empty((1, n_v), dtype=np.int64)
    state_rules(sf[0], si[0], seg, merge_theta, diverge_theta, conflicts, drivable, fillets,
                ring_radius, kp, levels, default[0], refused[0])
    path = np.full(n_agents, -1, dtype=np.int64)
    prior = np.empty(N_ACTIONS, dtype=np.int64)
    ordered = np.empty(N_ACTIONS, dtype=np.int64)
    mask = np.zeros(N_ACTIONS, dtype=np.int8)
    hard = np.zeros(N_ACTIONS, dtype=np.bool_)
    way_out = np.zeros(N_ACTIONS, dtype=np.bool_)
    fallback = np.empty(N_ACTIONS, dtype=np.int64)
    fs = np.empty_like(f)
    ins = np.empty_like(i)
    fr = np.empty_like(f)
    ir = np.empty_like(i)
    t_next = t + kp[P_DT]
    result = np.zeros((3, n_agents), dtype=np.int64)
    for k in range(n_agents):
        n = candidate_count(slots[k], 0, sf, si, default, diverge_theta, ring_radius, kp,
                            prior)
        mask[:] = 0
        for m in range(n):
            mask[prior[m]] = 1
        chosen = -1
        hard[:] = True
        way_out[:] = False
        for m in range(order_candidates(mask, proposed[k], ordered)):
            a = ordered[m]
            if mask[a] == 0:
                continue
            verdict = passes(k, a, path, f, i, t, default[0], refused[0], slots, seg,
                             merge_theta, diverge_theta, conflicts, drivable, fillets,
                             ring_radius, kp, sp, horizon, levels, fs, ins)
            if verdict == HARD_STEP:
                continue
            hard[a] = False
            way_out[a] = recovery_steps == 0 or recoverable(
                k, fs, ins, t_next, slots, seg, merge_theta, diverge_theta, conflicts, drivable,
                fillets, ring_radius, kp, levels, recovery_steps, fr, ir)
            if verdict == SAFE_STEP and way_out[a]:
                chosen = a
                break
        if chosen < 0:
            # The MCTS's fallback (held risk, default first) over the candidates that neither
            # crash nor force an entry in the step and leave a way out, else over those that
            # do not crash or force an entry, else over all: held, forcing in can look less
            # risky than waiting at the yield line in a passing car's zone (the nominal
            # drivers yield to a committed car).
            n_fb = 0
            for tier in range(3):
                for m in range(n):
                    a = prior[m]
                    if tier == 2 or (not hard[a] and (tier == 1 or way_out[a])):
                        fallback[n_fb] = a
                        n_fb += 1
                if n_fb > 0:
                    break
            risks = held_risks(0, k, fallback[:n_fb], np.zeros(n_fb, dtype=np.bool_),
                               np.zeros(n_fb), path, sf, si, st, default, seg, merge_theta,
                               diverge_theta, conflicts, drivable, fillets, ring_radius, kp, sp,
                               horizon, levels, slots, d_max, d_max)
            chosen = fallback[least_risky(risks)]
            result[R_FORCED, k] = 1
        result[R_ACTION, k] = chosen
        result[R_REPLACED, k] = 1 if chosen != proposed[k] else 0
        path[k] = chosen
    return result


@dataclass
class _View:
    """The shield's view of one env's parameters (cached per ``Params`` instance)."""

    params: Params
    geo: tuple[np.ndarray, ...]
    kp: np.ndarray
    sp: np.ndarray
    horizon: int
    levels: np.ndarray


class SafetyShield:
    """Validates proposed actions and substitutes safe ones (module docstring).

    Args:
        config: shield parameters (defaults when ``None``).
    """

    def __init__(self, config: ShieldConfig | None = None) -> None:
        self.config = ShieldConfig() if config is None else config
        self._view: _View | None = None

    def _view_of(self, params: Params) -> _View:
        if self._view is None or self._view.params is not params:
            self._view = _View(params=params, geo=params.geometry.kernel_arrays,
                               kp=nominal_kernel(params), sp=safety_vector(params),
                               horizon=params.safety.horizon,
                               levels=params.dynamics.a_max * np.asarray(ACCEL_FRACTIONS))
        return self._view

    def filter(self, actions: dict[str, Any], snapshot: Snapshot) -> ShieldOutcome:
        """The shielded actions of the live agents of ``snapshot``.

        Args:
            actions: one proposed action per live agent (``snapshot.agents``), in the env's
                action space (``snapshot.action_type``).
            snapshot: what the CAVs sense and share now (``env.snapshot()``).

        Returns:
            The :class:`ShieldOutcome`.

        Raises:
            ValueError: an action missing, for an agent that is not live, or outside the
                action space.
        """
        agents = sorted(snapshot.agents, key=snapshot.slot)
        if set(actions) != set(agents):
            raise ValueError(f"the shield needs one action per live agent {sorted(agents)}, "
                             f"got actions for {sorted(actions)}")
        if not agents:
            return ShieldOutcome({}, frozenset(), frozenset())
        params = snapshot.params
        space = action_space(snapshot.action_type, params)
        for agent in agents:
            validate(agent, actions[agent], snapshot.action_type, space)
        view = self._view_of(params)
        slots = np.array([snapshot.slot(a) for a in agents], dtype=np.int64)
        proposed = np.array([self._discrete(actions[a], snapshot.action_type, view.levels)
                             for a in agents], dtype=np.int64)
        state = snapshot.state
        result = shield_kernel(state.f, state.i, state.t, slots, proposed, *view.geo, view.kp,
                               view.sp, view.horizon, view.levels,
                               self.config.recovery_steps, self.config.fallback_horizon)
        out: dict[str, Any] = {}
        for k, agent in enumerate(agents):
            if result[R_REPLACED, k] == 0:
                out[agent] = actions[agent]
            elif snapshot.action_type == "discrete":
                out[agent] = int(result[R_ACTION, k])
            else:
                out[agent] = continuous_equivalent(state, params, int(slots[k]),
                                                   int(result[R_ACTION, k]))
        return ShieldOutcome(
            out, frozenset(a for k, a in enumerate(agents) if result[R_REPLACED, k]),
            frozenset(a for k, a in enumerate(agents) if result[R_FORCED, k]))

    @staticmethod
    def _discrete(action: Any, action_type: str, levels: np.ndarray) -> int:
        """The discrete action nearest a (validated) action: level of ``a``, rounded ``delta``."""
        if action_type == "discrete":
            return int(np.asarray(action).item())
        a, _, delta = np.asarray(action, dtype=np.float64)
        return N_ACCEL * (int(np.rint(delta)) + 1) + int(np.argmin(np.abs(levels - a)))


class ShieldPlanner:
    """Any planner behind a :class:`SafetyShield`.

    ``last_stats``: ``wall_time_s`` (inner planner and shield) [s], ``interventions``
    (agents whose action was replaced in this decision), ``agents`` (live agents),
    ``forced_agents`` (agents with no safe candidate), and the inner planner's statistics
    prefixed ``inner_``.

    Args:
        inner: the planner to shield: a registered name (``planners.names()``, or another
            ``NAME+shield``) or a planner object.
        shield_config: shield parameters (defaults when ``None``).
        **inner_overrides: keyword overrides of the inner planner (with a name only).

    Raises:
        ValueError: no ``inner``, an unknown inner planner name, or overrides with a planner
            object.
    """

    def __init__(self, inner: str | Planner | None = None, *,
                 shield_config: ShieldConfig | None = None, **inner_overrides: Any) -> None:
        if inner is None:
            raise ValueError("the shield needs an inner planner: planners.make('shield', "
                             "inner='ppo') or planners.make('ppo+shield')")
        if isinstance(inner, str):
            if not is_known(inner):
                raise ValueError(f"unknown inner planner {inner!r} of the shield; known "
                                 f"planners: {names()}")
            inner = make(inner, **inner_overrides)
        elif inner_overrides:
            raise ValueError(f"overrides {sorted(inner_overrides)} need an inner planner "
                             "given by name")
        self.inner = inner
        self.name = f"{inner.name}+shield"
        self.shield = SafetyShield(shield_config)
        self.last_stats: dict[str, float] = {}

    def reset(self, seed: int | None = None) -> None:
        """Reset the inner planner with ``seed`` (the shield itself is deterministic)."""
        self.inner.reset(seed)
        self.last_stats = {}

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """The inner planner's actions, shielded (one per live agent of ``snapshot``)."""
        start = time.perf_counter()
        outcome = self.shield.filter(self.inner.act(observations, snapshot), snapshot)
        self.last_stats = {
            "wall_time_s": time.perf_counter() - start,
            "interventions": float(len(outcome.intervened)),
            "agents": float(len(snapshot.agents)),
            "forced_agents": float(len(outcome.forced)),
            **{f"inner_{k}": v for k, v in self.inner.last_stats.items()}}
        return outcome.actions

