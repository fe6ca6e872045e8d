"""Pure-Nash-equilibrium planner over the held-action game of :mod:`baselines.games`.

At every decision the live CAVs play the normal-form game whose payoffs
:class:`~baselines.games.PayoffEvaluator` simulates. The planner returns a pure Nash
equilibrium: found by an exhaustive check of every profile when the table has at most
``NashConfig.exhaustive_max_profiles`` entries, else by iterated best response (players in
turn switch to a best response until nobody does) from ``restarts`` seeded random starts
plus the nominal profile. Among several equilibria it takes the one with the largest total
payoff (ties: the first in profile order). If none exists (or iterated best response finds
none), it returns the profile of least maximal regret ``max_i (max_{a_i'} u_i(a_i', a_-i) -
u_i(a))``, and ``last_stats["equilibrium"] = 0`` with its ``regret``.

The solvers work on plain payoff tables (``[N, n_1, ..., n_N]``, ``table[i][a]`` player
``i``'s payoff) and are tested on hand-made games.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.games import Game, GameConfig, GamePlanner, check_int, make_config

TOL = 1e-9
"""A best response must beat the current payoff by more than this to count as a deviation."""


@dataclass(frozen=True)
class NashConfig(GameConfig):
    """Nash planner settings (the payoff settings are :class:`GameConfig`'s)."""

    exhaustive_max_profiles: int = 200_000
    """Largest table checked exhaustively; larger ones use iterated best response [profiles]."""
    restarts: int = 8
    """Random starts of iterated best response (besides the nominal profile)."""
    max_sweeps: int = 50
    """Sweeps over the players per iterated-best-response run."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_int(self, "exhaustive_max_profiles", 1)
        check_int(self, "restarts", 0)
        check_int(self, "max_sweeps", 1)


def check_payoff_table(table: np.ndarray) -> np.ndarray:
    """Return ``table`` as float64 after checking it is a finite ``[N, n_1, ..., n_N]`` table.

    Raises:
        ValueError: if its shape is not that of an N-player table or a value is not finite.
    """
    t = np.asarray(table, dtype=np.float64)
    if t.ndim < 2 or t.shape[0] != t.ndim - 1 or not np.all(np.isfinite(t)):
        raise ValueError(f"payoff table must be finite [N, n_1, ..., n_N], got shape "
                         f"{np.shape(table)}")
    return t


def gains(table: np.ndarray) -> np.ndarray:
    """``[N, n_1, ..., n_N]``: each player's gain from its best deviation at each profile."""
    t = check_payoff_table(table)
    return np.stack([t[i].max(axis=i, keepdims=True) - t[i] for i in range(t.shape[0])])


def regret(table: np.ndarray) -> np.ndarray:
    """``[n_1, ..., n_N]`` maximal regret over the players at each profile (0 at a pure NE)."""
    return gains(table).max(axis=0)


def profile_regret(table: np.ndarray, profile: tuple[int, ...]) -> float:
    """:func:`regret` at one profile, from its ``sum_i n_i`` deviations alone."""
    t = np.asarray(table)
    return float(max(t[(i, *profile[:i], slice(None), *profile[i + 1:])].max()
                     - t[(i, *profile)] for i in range(t.shape[0])))


def pure_equilibria(table: np.ndarray, tol: float = TOL) -> list[tuple[int, ...]]:
    """All pure Nash equilibria, in profile (C) order."""
    return [tuple(int(x) for x in p) for p in np.argwhere(regret(table) <= tol)]


def _best_total(table: np.ndarray, profiles: list[tuple[int, ...]]) -> tuple[int, ...]:
    totals = [float(table[(slice(None), *p)].sum()) for p in profiles]
    return profiles[int(np.argmax(totals))]


def solve_exhaustive(table: np.ndarray) -> tuple[tuple[int, ...], dict[str, float]]:
    """The equilibrium of largest total payoff, else the least-regret profile.

    Returns:
        ``(profile, stats)``; stats ``equilibrium`` (1/0), ``n_equilibria``, ``regret``.
    """
    t = check_payoff_table(table)
    r = regret(t)
    eq = [tuple(int(x) for x in p) for p in np.argwhere(r <= TOL)]
    if eq:
        return _best_total(t, eq), {"equilibrium": 1.0, "n_equilibria": float(len(eq)),
                                    "regret": 0.0}
    least = float(r.min())
    ties = [tuple(int(x) for x in p) for p in np.argwhere(r <= least + TOL)]
    return _best_total(t, ties), {"equilibrium": 0.0, "n_equilibria": 0.0, "regret": least}


def iterated_best_response(table: np.ndarray, rng: np.random.Generator, restarts: int,
                           max_sweeps: int, start: tuple[int, ...] | None = None
                           ) -> tuple[tuple[int, ...], dict[str, float]]:
    """Iterated best response from ``start`` (if given) and ``restarts`` random profiles.

    Each run sweeps the players in order; a player moves to its first best response when it
    gains more than :data:`TOL`. A run that completes a sweep without a move has reached an
    equilibrium. Among the equilibria found, the largest total payoff; if none, the visited
    profile of least regret.

    Returns:
        ``(profile, stats)`` as :func:`solve_exhaustive`, ``n_equilibria`` counting the
        distinct equilibria found.
    """
    t = check_payoff_table(table)
    n = t.shape[0]
    sizes = t.shape[1:]
    starts = [] if start is None else [tuple(start)]
    starts += [tuple(int(rng.integers(s)) for s in sizes) for _ in range(restarts)]
    found: list[tuple[int, ...]] = []
    best_regret, best_profile = np.inf, starts[0] if starts else tuple([0] * n)
    for prof0 in starts:
        prof = list(prof0)
        for _ in range(max_sweeps):
            moved = False
            for i in range(n):
                idx = (i, *prof[:i], slice(None), *prof[i + 1:])
                values = t[idx]
                b = int(np.argmax(values))
                if values[b] > values[prof[i]] + TOL:
                    prof[i] = b
                    moved = True
            p = tuple(prof)
            r = profile_regret(t, p)
            if r < best_regret:
                best_regret, best_profile = r, p
            if not moved:
                if p not in found:
                    found.append(p)
                break
    if found:
        return _best_total(t, found), {"equilibrium": 1.0, "n_equilibria": float(len(found)),
                                       "regret": 0.0}
    return best_profile, {"equilibrium": 0.0, "n_equilibria": 0.0, "regret": best_regret}


class NashPlanner(GamePlanner):
    """Each decision: a pure Nash equilibrium of the held-action game (module docstring)."""

    name = "nash"

    def __init__(self, **overrides: Any) -> None:
        """Create the planner; keyword overrides are :class:`NashConfig` fields."""
        super().__init__(make_config(NashConfig, overrides))

    def solve(self, game: Game) -> tuple[tuple[int, ...], dict[str, float]]:
        """Exhaustive check or iterated best response, by table size."""
        cfg: NashConfig = self.config  # type: ignore[assignment]
        if game.table[0].size <= cfg.exhaustive_max_profiles:
            profile, stats = solve_exhaustive(game.table)
            return profile, {**stats, "exhaustive": 1.0}
        profile, stats = iterated_best_response(game.table, self._rng, cfg.restarts,
                                                cfg.max_sweeps,
                                                tuple(int(x) for x in game.nominal))
        return profile, {**stats, "exhaustive": 0.0}
