"""Array-based search tree of the MCTS: preallocated arrays indexed by node id.

No object per node: a :class:`Tree` is a handful of arrays of capacity ``M`` nodes, the
root is node 0, and the search kernels (``planners.search``) read and write them in place.

Levels: the children of a node at level ``l`` choose the action of planned agent
``l % A`` for look-ahead step ``l // A`` (``A`` planned agents, one tree level per agent).
A node whose level is a multiple of ``A`` (the root included) closes a joint action: its
world state is the state after the step, and its children start the next step.

Rows of ``ints`` (``[N_INT_ROWS, M]`` int64):

- ``T_PARENT``: parent node (-1 for the root).
- ``T_LEVEL``: tree level.
- ``T_ACTION``: discrete action chosen to reach the node (-1 for the root).
- ``T_BASE``: node whose stored state the children's step starts from (the node itself
  when it closes a joint action, else its parent's ``T_BASE``).
- ``T_N_CHILDREN``: children expanded so far (in ``children[node, :n]``).
- ``T_N_CAND``: candidate actions (in prior order in ``cand[node, :n]``).
- ``T_FLAGS``: bits :data:`SAFE`, :data:`DOOMED`, :data:`FORCED`, :data:`TERMINAL`,
  :data:`HARD`, :data:`UNVALUED`.
- ``T_GIVEN_UP``: bitmask of the planned agents (bit ``k``: agent ``k``) forced on the path
  from the root to the node, the node included; such an agent is not validated again below
  (one candidate, its default action, ``FORCED``).

Rows of ``floats`` (``[N_FLOAT_ROWS, M]`` float64):

- ``T_VISITS``: visit count ``N``.
- ``T_VALUE``: sum of the backed-up returns of the node's agent (the agent whose action
  the node is; ``Q = T_VALUE / T_VISITS``).
- ``T_RISK``: one-step risk score of the node's agent after the step (max ``Q / Q_th`` over
  its pairs, plus the C2B and yield shortfalls); it ranks the actions of an agent left with
  no safe one deeper in the tree, while in the first look-ahead step the fallback ranks them
  by their risk over its window, the horizon by default (``search.held_risk``).

``reward [M, A]``: each planned agent's value of the step the node's action belongs to
(with the actions not yet chosen at their defaults; exact for a node that closes a joint
action; not computed for an :data:`UNVALUED` node); ``value0 [M, A]``: each agent's return
estimated at expansion (step value + discounted rollout). See ``planners.rollout.step_values``.

``sf [M, N_FLOAT, V]`` / ``si [M, N_INT, V]`` / ``st [M]``: the world state after the node's
step (the root's: the decision state); ``default [M, V]``: the default discrete action of
every CAV slot in that state (-1 elsewhere), used for the agents not yet chosen and as the
first candidate; ``refused [M, V]``: 1 where gap acceptance holds the CAV at its next yield
point in that state (``planners.rollout.yield_refusals``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roundabout_env.state import N_FLOAT, N_INT

N_ACTIONS = 15
"""Discrete actions per agent (5 accelerations x 3 lane-change choices)."""

T_PARENT, T_LEVEL, T_ACTION, T_BASE, T_N_CHILDREN, T_N_CAND, T_FLAGS, T_GIVEN_UP = range(8)
N_INT_ROWS = 8
T_VISITS, T_VALUE, T_RISK = range(3)
N_FLOAT_ROWS = 3

SAFE = 1
"""Flag: the node's action passed the safety validation."""
DOOMED = 2
"""Flag: below the node, on a path the search took, the node's agent was left with no safe
action at its next choice (safe now, not later); the decision prefers other actions."""
FORCED = 4
"""Flag: the least risky action of an agent none of whose actions is safe at the node's
parent; admissible, so the search goes on for the other agents (and the planner returns an
action rather than nothing)."""
TERMINAL = 8
"""Flag: no planned agent is left on the road after the node's step."""
HARD = 16
"""Flag: the node's step crashed its agent, took it off the road, or took it past a yield
point whose gap was refused (``planners.rollout.passes_refused_gap``); the fallbacks of an
agent with no safe action take such an action only when every candidate is one."""
UNVALUED = 32
"""Flag: the node's action failed its agent's validation at expansion, so its step values
(``reward``) and the other agents' ``parts`` were not computed; they are if it is forced
(``search.value_node``)."""


@dataclass
class Tree:
    """The arrays of one search tree (module docstring); ``counts[0]`` is the node count.

    Attributes:
        ints: ``[N_INT_ROWS, M]`` int64.
        floats: ``[N_FLOAT_ROWS, M]`` float64.
        children: ``[M, 15]`` int64 child ids in expansion order (-1 where none).
        cand: ``[M, 15]`` int64 candidate actions in prior order.
        reward: ``[M, A]`` float64 step value of each planned agent.
        value0: ``[M, A]`` float64 return of each agent estimated at expansion.
        parts: ``[M, A, 2]`` float64: each planned agent's largest pair risk ratio ``Q /
            Q_th`` (0 without pairs) and its C2B distance ``d_c2b`` [m] in the node's state,
            from the node's assessment (``search.agent_parts``; not set for the root, only
            the node's own agent's for an :data:`UNVALUED` node).
        sf: ``[M, N_FLOAT, V]`` float64 states.
        si: ``[M, N_INT, V]`` int64 states.
        st: ``[M]`` state times [s].
        default: ``[M, V]`` int64 default discrete action per CAV slot (-1 elsewhere).
        refused: ``[M, V]`` int64, 1 where the CAV's gap is refused at its yield point.
        counts: ``[4]`` int64: nodes, expanded children, unsafe children, backed-up
            iterations.
        qbounds: ``[2]`` float64 minimum and maximum backed-up return seen (for the UCB
            normalisation).
    """

    ints: np.ndarray
    floats: np.ndarray
    children: np.ndarray
    cand: np.ndarray
    reward: np.ndarray
    value0: np.ndarray
    parts: np.ndarray
    sf: np.ndarray
    si: np.ndarray
    st: np.ndarray
    default: np.ndarray
    refused: np.ndarray
    counts: np.ndarray
    qbounds: np.ndarray

    @classmethod
    def allocate(cls, capacity: int, n_vehicles: int, n_agents: int) -> Tree:
        """Empty tree with room for ``capacity`` nodes over ``n_vehicles`` slots."""
        if capacity < 1:
            raise ValueError(f"tree capacity must be >= 1, got {capacity}")
        return cls(
            ints=np.full((N_INT_ROWS, capacity), -1, dtype=np.int64),
            floats=np.zeros((N_FLOAT_ROWS, capacity)),
            children=np.full((capacity, N_ACTIONS), -1, dtype=np.int64),
            cand=np.full((capacity, N_ACTIONS), -1, dtype=np.int64),
            reward=np.zeros((capacity, n_agents)),
            value0=np.zeros((capacity, n_agents)),
            parts=np.zeros((capacity, n_agents, 2)),
            sf=np.zeros((capacity, N_FLOAT, n_vehicles)),
            si=np.zeros((capacity, N_INT, n_vehicles), dtype=np.int64),
            st=np.zeros(capacity),
            default=np.full((capacity, n_vehicles), -1, dtype=np.int64),
            refused=np.zeros((capacity, n_vehicles), dtype=np.int64),
            counts=np.zeros(4, dtype=np.int64),
            qbounds=np.array([np.inf, -np.inf]),
        )

    def clear(self) -> None:
        """Empty the tree for a new search (node fields are written when a node is made)."""
        self.counts[:] = 0
        self.qbounds[:] = (np.inf, -np.inf)

    @property
    def n_nodes(self) -> int:
        """Nodes in use."""
        return int(self.counts[0])

    def node_children(self, node: int) -> np.ndarray:
        """Ids of the expanded children of ``node``, in expansion order."""
        return self.children[node, :self.ints[T_N_CHILDREN, node]]

    def flags(self, node: int) -> int:
        """Flag bits of ``node``."""
        return int(self.ints[T_FLAGS, node])

    def visits(self, node: int) -> float:
        """Visit count of ``node``."""
        return float(self.floats[T_VISITS, node])
