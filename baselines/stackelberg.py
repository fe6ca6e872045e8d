"""Stackelberg planner after Hang et al. (2021, IEEE TVT), over the game of :mod:`baselines.games`.

Hang et al. decide for CAVs at an unsignalized roundabout with a leader-follower game: the
vehicle with priority leads, the others follow, and each weighs safety, comfort and
efficiency by its personalised driving style. Here, at every decision:

* Priority order (``StackelbergConfig.priority``): ``"roundabout"`` (default) puts
  circulating vehicles (on the ring or leaving it) before entering ones, then orders by the
  distance along the route to the nearest conflict point ahead (merge or crossing; closer
  first; no conflict ahead counts as infinitely far), then by agent index; ``"distance"``
  uses the distance only; ``"agent"`` the agent index.
* Exact backward induction over that order on the payoff table (a multi-level Stackelberg
  game): the last follower best-responds to every choice of the players before it, each
  earlier player chooses anticipating the responses of all later ones, and the leader
  chooses first. Ties go to the lowest action index.
* Driving styles: ``GameConfig.styles`` (``"aggressive"``, ``"normal"``, ``"conservative"``
  weights on the payoff components, :data:`baselines.games.STYLE_WEIGHTS`); all ``"normal"``
  by default, which is the shared reward unchanged.

:func:`stackelberg_solution` works on a plain payoff table and is tested on hand-made games.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.games import Game, GameConfig, GamePlanner, make_config
from baselines.nash import check_payoff_table, profile_regret
from roundabout_env.dynamics import route_paths
from roundabout_env.env import Snapshot
from roundabout_env.geometry import RING
from roundabout_env.state import I_STAGE

PRIORITIES = ("roundabout", "distance", "agent")


@dataclass(frozen=True)
class StackelbergConfig(GameConfig):
    """Stackelberg planner settings (the payoff settings are :class:`GameConfig`'s)."""

    priority: str = "roundabout"
    """Leader order rule, one of :data:`PRIORITIES` (module docstring)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.priority not in PRIORITIES:
            raise ValueError(f"invalid config value priority={self.priority!r}: expected one "
                             f"of {PRIORITIES}")


def stackelberg_solution(table: np.ndarray, order: list[int] | tuple[int, ...]
                         ) -> tuple[int, ...]:
    """Backward induction of the multi-level leader-follower game.

    Args:
        table: ``[N, n_1, ..., n_N]`` payoffs.
        order: the players from leader to last follower (a permutation of ``range(N)``).

    Returns:
        The profile of action indices (in player order) on the induced path.

    Raises:
        ValueError: a malformed table or an order that is not a permutation.
    """
    t = check_payoff_table(table)
    n = t.shape[0]
    if sorted(order) != list(range(n)):
        raise ValueError(f"order must be a permutation of range({n}), got {order}")
    # Axes in leader-to-follower order: v[k] is the payoff of the k-th mover.
    v = np.transpose(t[list(order)], (0, *[1 + p for p in order]))
    responses: list[np.ndarray] = []
    for level in range(n - 1, 0, -1):
        br = np.argmax(v[level], axis=-1)  # [n_(0)..n_(level-1)]
        responses.append(br)
        v = np.take_along_axis(v, br[None, ..., None], axis=-1)[..., 0]
    chosen = [int(np.argmax(v[0]))]
    for br in reversed(responses):
        chosen.append(int(br[tuple(chosen)]))
    profile = [0] * n
    for k, p in enumerate(order):
        profile[p] = chosen[k]
    return tuple(profile)


def conflict_distances(snapshot: Snapshot, slots: np.ndarray) -> np.ndarray:
    """``[N]`` distance along each slot's route to the nearest conflict point ahead [m].

    From the simulator's own route pieces and conflict distances (``dynamics.route_paths``);
    ``inf`` where no conflict point lies ahead.
    """
    state, params = snapshot.state, snapshot.params
    geo = params.geometry.kernel_arrays
    _, _, d_major, d_minor = route_paths(state.f, state.i, geo[0], geo[1], geo[2], geo[3], geo[6])
    d = np.concatenate([d_major[:, slots], d_minor[:, slots]])
    d = np.where(np.isnan(d) | (d < 0.0), np.inf, d)
    return d.min(axis=0)


def priority_order(snapshot: Snapshot, game: Game, rule: str) -> list[int]:
    """Players (indices into ``game.agents``) from leader to last follower by ``rule``."""
    index = [int(a.split("_")[1]) for a in game.agents]
    if rule == "agent":
        return sorted(range(len(index)), key=lambda k: index[k])
    dist = conflict_distances(snapshot, game.slots)
    entering = snapshot.state.i[I_STAGE, game.slots] < RING
    if rule == "distance":
        return sorted(range(len(index)), key=lambda k: (dist[k], index[k]))
    return sorted(range(len(index)), key=lambda k: (bool(entering[k]), dist[k], index[k]))


class StackelbergPlanner(GamePlanner):
    """Each decision: the leader-follower solution in priority order (module docstring)."""

    name = "stackelberg"

    def __init__(self, **overrides: Any) -> None:
        """Create the planner; keyword overrides are :class:`StackelbergConfig` fields."""
        super().__init__(make_config(StackelbergConfig, overrides))
        self._snapshot: Snapshot | None = None

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """One action per live agent of ``snapshot``."""
        self._snapshot = snapshot
        try:
            return super().act(observations, snapshot)
        finally:
            self._snapshot = None

    def solve(self, game: Game) -> tuple[tuple[int, ...], dict[str, float]]:
        """Backward induction in the priority order of the current snapshot."""
        assert self._snapshot is not None
        cfg: StackelbergConfig = self.config  # type: ignore[assignment]
        order = priority_order(self._snapshot, game, cfg.priority)
        profile = stackelberg_solution(game.table, order)
        r = profile_regret(game.table, profile)
        leader = int(game.agents[order[0]].split("_")[1])
        return profile, {"leader_agent": float(leader), "regret": r,
                         "equilibrium": float(r <= 1e-9)}
