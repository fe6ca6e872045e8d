"""Safety-pruned multi-agent MCTS (paper Sec. IV) behind the common agent API.

The planner reads the env's ``snapshot()``, searches with the simulator's own ``step``
kernel, safety assessment and reward components (``planners.search``, ``planners.rollout``,
array tree in ``planners.tree``), and returns one discrete action per live CAV (converted to
the continuous ``(a, phi_dot, delta)`` form, with the lane keeper's heading rate, when the
env uses continuous actions).

Modes (:attr:`MctsConfig.mode`):

- ``"joint"`` (default): one tree over the joint action of all live CAVs, expanded agent by
  agent (one tree level per CAV, in slot order), the safety mask of each agent's actions
  computed with the actions already fixed for the earlier agents and the default actions
  for the later ones. Each agent's level is searched on its own value: its credit of the
  paper's reward, by the allocation ``params.paper_reward.credit_method`` names (Shapley,
  equal or distance-weighted; ``planners.rollout.step_values``).
- ``"decoupled"``: decoupled UCT (``planners.decoupled``): one tree level per look-ahead
  step, each CAV choosing its action by UCB1 over its own statistics (of its own credit) at
  the node.
- ``"decentralised"``: each CAV plans alone (its own tree and budget), the other CAVs
  predicted by the default policy; its value is its cooperative reward ``Q_self + lambda
  Q_other``.

Look-ahead model: inside the tree the HDVs follow their nominal IDM (noise off), so tree
nodes hold deterministic states and the uncertainty of the HDVs enters the safety
validation through the assessment's covariance and ``C_ih``; in the rollouts the HDVs are
sampled from the simulator's noise model (the lane-specific predictive distribution), with
draws from the planner's own generator. The HDVs' drivers and exits are the view's (the
population's mean driver and a guessed exit) in the tree and, by default, in the rollouts;
with :attr:`MctsConfig.belief` each rollout draws them from a belief over the hidden
drivers (``planners.belief``: particles reweighted by the accelerations seen, an exit
distribution from the position, lane and indicator), on the belief's own generator. The
default policy of rollouts and of the agents not yet chosen is the noise-free IDM
(``planners.default_policy``). The chosen subtree is not reused at the next decision: the
world the env produces differs from the nominal node state (HDV noise), so the old
statistics would belong to another state.

Budget: ``iterations`` per decision (deterministic for a seed) and, optionally,
``time_budget_s`` (wall clock; the search stops at whichever comes first, so results then
depend on the machine's speed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np

from planners.belief import BeliefConfig, DriverBelief
from planners.decoupled import ArmStats, decide_decoupled, iterate_decoupled
from planners.rollout import (
    N_VALUE_CFG,
    V_FLOOR,
    V_LAMBDA,
    V_METHOD,
    V_W_COALITION,
    VALUE_TEAM,
    no_draws,
)
from planners.search import (
    C_ALPHA_PW,
    C_C_PW,
    C_D_MAX,
    C_E_EXP,
    C_FALLBACK_HOLD,
    C_FALLBACK_STEPS,
    C_GAMMA,
    C_HORIZON_VALUE,
    C_V_DES,
    K_EXPANDED,
    K_ITERATIONS,
    K_NODES,
    K_UNSAFE,
    N_CFG,
    decide,
    init_root,
    iterate,
)
from planners.tree import N_ACTIONS, T_LEVEL, Tree
from roundabout_env.actions import ACCEL_FRACTIONS, continuous_equivalent
from roundabout_env.config import Params, apply_overrides
from roundabout_env.credit import CREDIT_CODES
from roundabout_env.env import Snapshot
from roundabout_env.safety.params import nominal_kernel, safety_vector
from roundabout_env.state import ACTIVE, F_V, I_IS_CAV, I_STATUS

MODES = ("joint", "decoupled", "decentralised")
RISK_MODELS = ("adaptive", "fixed")
STANDSTILL = 0.1
"""Speed below which a CAV counts as standing (``MctsConfig.standoff_s``) [m/s]."""

FIXED_RISK_OVERRIDES: tuple[tuple[str, Any], ...] = (
    ("kappa_v", 0.0), ("beta_v", 0.0), ("beta_phi", 0.0), ("beta_l", 0.0),
    ("zone_factor", False), ("w2_cc", 0.0), ("w2_ch", 0.0), ("w3_ch", 0.0),
    ("uncertainty_model", "deterministic"),
)
"""Safety-config overrides of ``risk_model="fixed"`` (the paper's "Baseline": MCTS without
adaptive risk evaluation): ``d_safe = d_min`` (no speed, heading, lane or interaction-zone
factor),
``Q = w1 r_inst`` (no temporal risk, no ``C_ih``) and a deterministic HDV prediction."""


@dataclass(frozen=True)
class MctsConfig:
    """Search parameters of :class:`MctsPlanner`."""

    iterations: int = 200
    """Iterations per decision (per CAV in ``"decentralised"`` mode) [-]."""
    time_budget_s: float | None = None
    """Optional wall-clock budget per decision [s]; ``None``: iterations only."""
    d_max: int = 8
    """Look-ahead horizon in steps of ``dt`` (tree and rollout together) [-]."""
    e_exp: float = 0.7
    """UCB1 exploration constant ``e_exp``, on returns normalised to ``[0, 1]`` by the range
    seen in the tree [-]."""
    gamma: float = 0.95
    """Discount per step [-]."""
    widening_c: float = 1.0
    """Progressive widening: a node with ``N`` visits has at most ``ceil(c (N + 1)^alpha)``
    children (candidates in prior order); ``<= 0`` expands all before going deeper [-]."""
    widening_alpha: float = 0.5
    """Exponent ``alpha`` of the progressive widening [-]."""
    mode: str = "joint"
    """``"joint"``, ``"decoupled"`` or ``"decentralised"`` (module docstring)."""
    risk_model: str = "adaptive"
    """``"adaptive"``: the assessment of ``params.safety`` (the proposed method);
    ``"fixed"``: :data:`FIXED_RISK_OVERRIDES` (the paper's "Baseline")."""
    rollout_noise: bool = True
    """Sample the HDVs from the simulator's noise model in rollouts (else nominal IDM)."""
    max_nodes: int = 20000
    """Nodes the search may use with a time budget (else ``4 iterations + 1``); the tree has
    ``15 A`` more for the decision walk [-]."""
    chunk: int = 4
    """Iterations between two clock checks when a time budget is set [-]."""
    belief: BeliefConfig | None = None
    """Draw the HDVs' drivers and exits of every rollout from a belief
    (``planners.belief``); ``None``: the view's mean driver and guessed exit."""
    horizon_value: float = 0.0
    """Weight of a leaf value at the horizon (``rollout.horizon_value``): each planned CAV on
    the road is charged ``-w_v (v - v_des)^2`` for every step after the horizon as if it
    kept its speed there; 0 (the paper): the return ends at the horizon [-]."""
    fallback_steps: int | None = None
    """Steps over which the fallback of an agent with no safe action scores each candidate
    held (``search.held_risk``); ``None``: ``d_max`` [-]."""
    fallback_hold_steps: int | None = None
    """Steps of that window for which the candidate is held, the agent's default action
    after (``search.held_risk``); ``None``: the whole window [-]."""
    standoff_s: float | None = None
    """A CAV that has stood (below ``STANDSTILL``) with no safe action for this long takes
    its default action, unless that is ``HARD`` (``search.force_least_risky``); ``None``
    (the paper): never. Joint and decentralised modes [s]."""

    def __post_init__(self) -> None:
        """Validate the fields (``ValueError`` naming the field)."""
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if self.time_budget_s is not None and not self.time_budget_s > 0:
            raise ValueError(f"time_budget_s must be > 0 or None, got {self.time_budget_s}")
        if self.d_max < 1:
            raise ValueError(f"d_max must be >= 1, got {self.d_max}")
        if not self.e_exp >= 0:
            raise ValueError(f"e_exp must be >= 0, got {self.e_exp}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if not 0.0 < self.widening_alpha <= 1.0:
            raise ValueError(f"widening_alpha must be in (0, 1], got {self.widening_alpha}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.risk_model not in RISK_MODELS:
            raise ValueError(f"risk_model must be one of {RISK_MODELS}, got {self.risk_model!r}")
        if not self.horizon_value >= 0.0 or (self.horizon_value > 0.0 and self.gamma >= 1.0):
            raise ValueError(f"horizon_value must be >= 0, and 0 unless gamma < 1, got "
                             f"{self.horizon_value} with gamma {self.gamma}")
        if self.fallback_steps is not None and self.fallback_steps < 1:
            raise ValueError(f"fallback_steps must be >= 1 or None, got {self.fallback_steps}")
        if self.fallback_hold_steps is not None and self.fallback_hold_steps < 1:
            raise ValueError(f"fallback_hold_steps must be >= 1 or None, got "
                             f"{self.fallback_hold_steps}")
        if self.standoff_s is not None and (not self.standoff_s > 0.0
                                            or self.mode == "decoupled"):
            raise ValueError(f"standoff_s must be > 0 or None, and None in the decoupled "
                             f"mode, got {self.standoff_s} in mode {self.mode!r}")
        if self.max_nodes < 2 or self.chunk < 1:
            raise ValueError(f"max_nodes must be >= 2 and chunk >= 1, got {self.max_nodes}, "
                             f"{self.chunk}")


@dataclass
class _World:
    """The planner's view of one env's parameters (cached per ``Params`` instance)."""

    params: Params
    geo: tuple[np.ndarray, ...]
    kp_nominal: np.ndarray
    kp_rollout: np.ndarray
    sp: np.ndarray
    horizon: int
    w: np.ndarray
    levels: np.ndarray
    cfg: np.ndarray
    credit: np.ndarray
    team: np.ndarray
    lambda_cav: float


class MctsPlanner:
    """Safety-pruned MCTS over the discrete actions of the live CAVs (module docstring)."""

    def __init__(self, config: MctsConfig | None = None, *, name: str = "mcts",
                 **overrides: Any) -> None:
        """Create the planner.

        Args:
            config: search parameters (defaults when ``None``).
            name: the planner's name in tables.
            **overrides: :class:`MctsConfig` fields replacing those of ``config``.

        Raises:
            ValueError: an unknown field or an invalid value.
        """
        base = MctsConfig() if config is None else config
        unknown = set(overrides) - set(MctsConfig.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown MctsConfig field(s) {sorted(unknown)}; known: "
                             f"{sorted(MctsConfig.__dataclass_fields__)}")
        self.config = replace(base, **overrides)
        self.name = name
        self.last_stats: dict[str, float] = {}
        """Statistics of the last decision: ``wall_time_s`` [s], ``iterations``, ``nodes``,
        ``expanded``, ``pruned_share``, ``depth_reached`` (look-ahead steps),
        ``backed_up_iterations``, ``forced_agents`` (agents with no safe action, given their
        least risky one) and ``agents`` (live agents decided); the benchmark sums the last two
        into ``forced_share``."""
        self.last_safe: dict[str, bool] = {}
        """Per agent of the last decision: whether its action passed the safety validation
        (``False``: it had no safe action and was given its least risky one)."""
        self._rng = np.random.default_rng(0)
        self._belief_rng = np.random.default_rng(np.random.SeedSequence(0).spawn(1)[0])
        self._belief: DriverBelief | None = None
        self._world: _World | None = None
        self.last_tree: Tree | None = None
        """The tree of the last search (the last agent's in ``"decentralised"`` mode); it is
        reused, so read it before the next ``act``."""
        self._trees: dict[tuple[int, int, int], Tree] = {}
        self._stood: dict[str, float] = {}
        self._last_t = -math.inf

    def reset(self, seed: int | None = None) -> None:
        """Reseed the look-ahead's HDV draws and forget the belief (same seed, same decisions).

        The belief draws from a stream spawned from ``seed`` (``SeedSequence.spawn``),
        independent of the rollout noise's.
        """
        self._rng = np.random.default_rng(seed)
        self._belief_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        self._belief = None
        self._stood = {}
        self._last_t = -math.inf
        self.last_stats = {}
        self.last_safe = {}

    def _view(self, params: Params) -> _World:
        if self._world is not None and self._world.params is params:
            return self._world
        cfg = self.config
        inner = params
        if cfg.risk_model == "fixed":
            inner = apply_overrides(params, dict(FIXED_RISK_OVERRIDES))
        d = params.dynamics
        vec = np.zeros(N_CFG)
        vec[C_GAMMA] = cfg.gamma
        vec[C_E_EXP] = cfg.e_exp
        vec[C_C_PW] = cfg.widening_c
        vec[C_ALPHA_PW] = cfg.widening_alpha
        vec[C_D_MAX] = cfg.d_max
        vec[C_V_DES] = d.v_des
        vec[C_HORIZON_VALUE] = cfg.horizon_value
        vec[C_FALLBACK_STEPS] = cfg.d_max if cfg.fallback_steps is None else cfg.fallback_steps
        vec[C_FALLBACK_HOLD] = (vec[C_FALLBACK_STEPS] if cfg.fallback_hold_steps is None
                                else cfg.fallback_hold_steps)
        nominal = nominal_kernel(inner)
        reward = params.paper_reward
        credit = np.zeros(N_VALUE_CFG)
        credit[V_METHOD] = CREDIT_CODES[reward.credit_method]
        credit[V_LAMBDA] = reward.lambda_cav
        credit[V_W_COALITION] = reward.w_coalition
        credit[V_FLOOR] = reward.distance_floor
        team = np.zeros(N_VALUE_CFG)
        team[V_METHOD] = VALUE_TEAM
        self._world = _World(
            params=params, geo=params.geometry.kernel_arrays, kp_nominal=nominal,
            kp_rollout=inner.kernel if cfg.rollout_noise else nominal,
            sp=safety_vector(inner), horizon=inner.safety.horizon,
            w=params.paper_reward.vector, levels=d.a_max * np.asarray(ACCEL_FRACTIONS),
            cfg=vec, credit=credit, team=team, lambda_cav=reward.lambda_cav)
        return self._world

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """One action per live agent of ``snapshot`` (in the env's action space)."""
        start = time.perf_counter()
        agents = list(snapshot.agents)
        if not agents:
            self.last_stats = {"wall_time_s": time.perf_counter() - start}
            self.last_safe = {}
            return {}
        view = self._view(snapshot.params)
        state = snapshot.state
        slots = np.array([snapshot.slot(a) for a in agents], dtype=np.int64)
        cav = (state.i[I_IS_CAV] == 1) & (state.i[I_STATUS] == ACTIVE)
        self._observe(snapshot, view)
        standoff = self._standoffs(agents, state.t)
        totals = np.zeros(6)
        if self.config.mode in ("joint", "decoupled"):
            wt = cav.astype(np.float64)
            chosen, safe = self._search(view, state, slots, wt, view.credit, standoff, start,
                                        totals)
        else:
            chosen = np.empty(len(agents), dtype=np.int64)
            safe = np.empty(len(agents), dtype=np.int64)
            for k, slot in enumerate(slots):
                wt = view.lambda_cav * cav.astype(np.float64)
                wt[slot] = 1.0
                c, s = self._search(view, state, slots[k:k + 1], wt, view.team,
                                    standoff[k:k + 1], start, totals)
                chosen[k], safe[k] = c[0], s[0]
        self._count_standing(agents, slots, state, safe, snapshot.params.dynamics.dt)
        out = {a: self._to_env_action(int(chosen[k]), int(slots[k]), snapshot, view)
               for k, a in enumerate(agents)}
        self.last_safe = {a: bool(safe[k]) for k, a in enumerate(agents)}
        expanded = totals[1]
        self.last_stats = {
            "wall_time_s": time.perf_counter() - start,
            "iterations": float(totals[0]),
            "nodes": float(totals[2]),
            "expanded": float(expanded),
            "pruned_share": float(totals[3] / expanded) if expanded else 0.0,
            "depth_reached": float(totals[4]),
            "backed_up_iterations": float(totals[5]),
            "forced_agents": float(np.sum(safe == 0)),
            "agents": float(len(agents)),
        }
        return out

    def _standoffs(self, agents: list[str], t: float) -> np.ndarray:
        """``[A]`` whether each agent has stood without a safe action for ``standoff_s``.

        A new episode (the clock went back) forgets the counts.
        """
        if t <= self._last_t:
            self._stood = {}
        self._last_t = t
        limit = self.config.standoff_s
        if limit is None:
            return np.zeros(len(agents), dtype=np.bool_)
        return np.array([self._stood.get(a, 0.0) >= limit - 1e-9 for a in agents],
                        dtype=np.bool_)

    def _count_standing(self, agents: list[str], slots: np.ndarray, state: Any,
                        safe: np.ndarray, dt: float) -> None:
        """Add ``dt`` [s] to each agent that stands without a safe action, else reset it.

        Once past ``standoff_s`` an agent keeps counting while it has no safe action, moving
        or not, so that it does not stop again as soon as it creeps off.
        """
        if self.config.standoff_s is None:
            return
        limit = self.config.standoff_s
        stood = {}
        for k, a in enumerate(agents):
            before = self._stood.get(a, 0.0)
            standing = state.f[F_V, slots[k]] < STANDSTILL or before >= limit - 1e-9
            if safe[k] == 0 and standing:
                stood[a] = before + dt
        self._stood = stood

    def _observe(self, snapshot: Snapshot, view: _World) -> None:
        """Update the belief with this step's view (a new belief for a new episode)."""
        cfg = self.config.belief
        if cfg is None:
            return
        belief = self._belief
        state = snapshot.state
        if belief is None or belief.known.shape[0] != state.n or \
                (belief.last_t is not None and state.t <= belief.last_t):
            belief = self._belief = DriverBelief(cfg, state.n, self._belief_rng)
        belief.update(state, snapshot.indicators, snapshot.params, view.kp_nominal,
                      view.levels)

    def _search(self, view: _World, state: Any, slots: np.ndarray, wt: np.ndarray,
                vc: np.ndarray, standoff: np.ndarray, start: float,
                totals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        n_agents = slots.shape[0]
        timed = cfg.time_budget_s is not None
        search = cfg.max_nodes if timed else 4 * cfg.iterations + 1
        capacity = search + N_ACTIONS * n_agents  # the decision walk's reserve
        tree = self._tree(capacity, state.n, n_agents)
        tree.sf[0] = state.f
        tree.si[0] = state.i
        tree.st[0] = state.t
        geo = view.geo
        init_root(tree.ints, tree.floats, tree.cand, tree.sf, tree.si, tree.default,
                  tree.refused, tree.counts, *geo, view.kp_nominal, view.levels, slots)
        common = (tree.ints, tree.floats, tree.children, tree.cand, tree.reward, tree.value0,
                  tree.parts, tree.sf, tree.si, tree.st, tree.default, tree.refused, tree.counts,
                  tree.qbounds, *geo, view.kp_nominal, view.kp_rollout, view.sp, view.horizon,
                  view.w, view.levels, slots, wt, view.cfg, vc)
        decoupled = cfg.mode == "decoupled"
        if decoupled:
            arms = ArmStats.allocate(capacity, n_agents)
            rest = (tree.ints, tree.floats, tree.reward, tree.value0, tree.sf, tree.si, tree.st,
                    tree.default, tree.refused, tree.counts, tree.qbounds, arms.stats,
                    arms.flags, arms.cand, arms.n_cand)
        step = cfg.chunk if timed else cfg.iterations
        done = 0
        first = None
        while done < cfg.iterations and tree.counts[K_NODES] < search:
            n_it = min(step, cfg.iterations - done)
            shape = (n_it, cfg.d_max, 2, state.n)  # drawn per chunk: a time budget lifts
            noise = self._rng.standard_normal(shape) if cfg.rollout_noise else np.zeros(shape)
            drivers = no_draws(n_it, state.n) if self._belief is None else \
                self._belief.sample(n_it, state)
            if first is None:
                first = noise[0], drivers[0]
            if decoupled:
                iterate_decoupled(*rest, arms.joint, arms.links, *geo, view.kp_nominal,
                                  view.kp_rollout, view.sp, view.horizon, view.w, view.levels,
                                  slots, wt, view.cfg, vc, noise, drivers)
            else:
                iterate(*common, noise, drivers)
            done += n_it
            if timed and time.perf_counter() - start >= cfg.time_budget_s:
                break
        if decoupled:
            result = decide_decoupled(tree.floats, *rest[4:], *geo, view.kp_nominal, view.sp,
                                      view.horizon, view.levels, slots, view.cfg)
        else:
            result = decide(*common, *first, standoff)
        self.last_tree = tree
        counts = tree.counts
        totals[0] += done
        totals[1] += counts[K_EXPANDED]
        totals[2] += counts[K_NODES]
        totals[3] += counts[K_UNSAFE]
        levels = tree.ints[T_LEVEL, :counts[K_NODES]]
        totals[4] = max(totals[4], float(levels.max()) / (1 if decoupled else n_agents))
        totals[5] += counts[K_ITERATIONS]
        return result[0], result[1]

    def _tree(self, capacity: int, n_vehicles: int, n_agents: int) -> Tree:
        """An empty tree of this shape, reused across decisions.

        Allocating 20,000 nodes costs several milliseconds, a time budget's worth.
        """
        key = (capacity, n_vehicles, n_agents)
        tree = self._trees.get(key)
        if tree is None:
            if len(self._trees) >= 8:
                self._trees.clear()
            tree = self._trees[key] = Tree.allocate(capacity, n_vehicles, n_agents)
        tree.clear()
        return tree

    @staticmethod
    def _to_env_action(action: int, slot: int, snapshot: Snapshot, view: _World) -> Any:
        if snapshot.action_type == "discrete":
            return action
        return continuous_equivalent(snapshot.state, snapshot.params, slot, action)


def mcts_d8(**overrides: Any) -> MctsPlanner:
    """The proposed method: adaptive risk, ``d_max = 8``."""
    return MctsPlanner(MctsConfig(d_max=8), name="mcts-d8", **overrides)


def mcts_d3(**overrides: Any) -> MctsPlanner:
    """Adaptive risk with a short horizon, ``d_max = 3``."""
    return MctsPlanner(MctsConfig(d_max=3), name="mcts-d3", **overrides)


def mcts_baseline(**overrides: Any) -> MctsPlanner:
    """MCTS without adaptive risk evaluation (``risk_model="fixed"``, deterministic HDVs)."""
    return MctsPlanner(MctsConfig(d_max=8, risk_model="fixed", rollout_noise=False),
                       name="mcts-baseline", **overrides)


def mcts_d8_belief(**overrides: Any) -> MctsPlanner:
    """The proposed method with its rollouts drawn from a belief over the hidden drivers."""
    return MctsPlanner(MctsConfig(d_max=8, belief=BeliefConfig()), name="mcts-d8-belief",
                       **overrides)


HORIZON_VALUE_WEIGHT = 3.0
"""``MctsConfig.horizon_value`` of the registered ``mcts-d8-hv`` [-]."""
HV_FALLBACK_STEPS = 16
"""``MctsConfig.fallback_steps`` of the registered ``mcts-d8-hv``: twice its horizon [-]."""
HV_CONFIG = MctsConfig(d_max=8, horizon_value=HORIZON_VALUE_WEIGHT,
                       fallback_steps=HV_FALLBACK_STEPS)
"""The configuration of ``mcts-d8-hv``, which its ``-cl`` and ``-creep`` variants extend."""


def mcts_d8_hv(**overrides: Any) -> MctsPlanner:
    """The proposed method looking past its horizon.

    A leaf value for the speed after it, and a fallback that scores an agent's held actions
    over twice its length.
    """
    return MctsPlanner(HV_CONFIG, name="mcts-d8-hv", **overrides)


CLOSED_LOOP_HOLD_STEPS = 1
"""``MctsConfig.fallback_hold_steps`` of the registered ``-cl`` variants: the fallback scores
each candidate taken for one step, the agent's default action after [-]."""


def mcts_d8_cl(**overrides: Any) -> MctsPlanner:
    """The proposed method whose fallback scores each candidate as its first step only.

    An agent with no safe action takes the candidate least risky as one step followed by
    its default action, not held over the fallback window (``MctsConfig.fallback_hold_steps``).
    """
    return MctsPlanner(MctsConfig(d_max=8, fallback_hold_steps=CLOSED_LOOP_HOLD_STEPS),
                       name="mcts-d8-cl", **overrides)


def mcts_d8_hv_cl(**overrides: Any) -> MctsPlanner:
    """``mcts-d8-hv`` whose fallback scores each candidate as its first step only."""
    return MctsPlanner(replace(HV_CONFIG, fallback_hold_steps=CLOSED_LOOP_HOLD_STEPS),
                       name="mcts-d8-hv-cl", **overrides)


STANDOFF_S = 3.0
"""``MctsConfig.standoff_s`` of the registered ``mcts-d8-hv-creep``: twice the slowest default
driver's reaction time (1.5 s), chosen before it was measured [s]."""


def mcts_d8_hv_creep(**overrides: Any) -> MctsPlanner:
    """``mcts-d8-hv`` that creeps through a standoff.

    A CAV that has stood with no safe action for ``STANDOFF_S`` takes its default action
    unless that is ``HARD`` (``MctsConfig.standoff_s``).
    """
    return MctsPlanner(replace(HV_CONFIG, standoff_s=STANDOFF_S), name="mcts-d8-hv-creep",
                       **overrides)


def mcts_d8_mode(mode: str, **overrides: Any) -> MctsPlanner:
    """The proposed method in another search mode (``"decoupled"`` or ``"decentralised"``)."""
    return MctsPlanner(MctsConfig(d_max=8, mode=mode), name=f"mcts-d8-{mode}", **overrides)


def mcts_d8_anytime(budget_ms: int, **overrides: Any) -> MctsPlanner:
    """The proposed method on a wall-clock budget of ``budget_ms`` per decision.

    The iteration cap is lifted (``iterations=100000``), so the clock alone ends the search
    and the result depends on the machine's speed (and its load).
    """
    return MctsPlanner(MctsConfig(d_max=8, iterations=100000, time_budget_s=budget_ms / 1e3),
                       name=f"mcts-d8-t{budget_ms}", **overrides)


mcts_d8_decoupled = partial(mcts_d8_mode, "decoupled")
mcts_d8_decentralised = partial(mcts_d8_mode, "decentralised")
ANYTIME_BUDGETS_MS = (5, 10, 20, 50)
"""Budgets of the registered anytime variants ``mcts-d8-t5`` .. ``mcts-d8-t50`` [ms]."""
mcts_d8_t5 = partial(mcts_d8_anytime, 5)
mcts_d8_t10 = partial(mcts_d8_anytime, 10)
mcts_d8_t20 = partial(mcts_d8_anytime, 20)
mcts_d8_t50 = partial(mcts_d8_anytime, 50)
