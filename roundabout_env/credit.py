"""Credit allocation over the CAVs of a step (paper Sec. III-D, with an erratum).

The erratum: docs/design.md, "Departures from the printed paper: Rewards".

The players are the CAVs (HDVs are not players). Every method allocates the value of the
grand coalition of a *pairwise game*: each player ``i`` has an individual value ``R_i`` (its
cooperative reward) and each pair ``i < j`` an interaction term ``w_ij`` that counts only
when both are in the coalition,

``v(c) = sum_{i in c} R_i + sum_{i < j in c} w_ij``.

Why not the printed value ``v(c) = sum_{j in c} R_j``: that game is additive, so its Shapley
value is exactly ``phi_i = v({i}) = R_i`` for any weights. The printed global reward
``sum_i phi_i R_i`` is then ``sum_i R_i^2``, which grows as the (mostly negative) rewards get
more negative: it rewards risk. A value with interaction terms is not additive, the Shapley
value then carries information beyond ``R_i`` (the share of the jointly caused outcome), and
each CAV's credit is its ``phi_i``. For the pairwise game the Shapley value has the closed
form ``phi_i = R_i + 1/2 sum_{j != i} w_ij`` (each pair's interaction split equally: the two
orders in which ``i`` and ``j`` can join are equally likely). :func:`credit` computes it by
exact enumeration over all ``2^N`` coalitions (:func:`pairwise_game_values` and
:func:`shapley_from_values`, which work for any coalition value table), and the tests check
the enumeration against the closed form.

Methods (all efficient: the credits sum to the grand-coalition value ``v(N)``):

* ``"shapley"`` (default): the exact Shapley value, by enumeration for ``N <=``
  :data:`MAX_EXACT_PLAYERS`, by the closed form (exact for this game) beyond.
* ``"equal"``: ``v(N) / N`` each.
* ``"distance_weighted"``: ``v(N)`` split in shares inversely proportional to each CAV's
  distance to the interaction (nearest conflict point or vehicle, see
  :func:`roundabout_env.rewards.conflict_distances`): ``s_i = (1 / max(d_i, d_floor)) /
  sum_k (1 / max(d_k, d_floor))``. The CAVs closest to the conflict carry most of the joint
  outcome, good or bad.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CREDIT_METHODS = ("shapley", "equal", "distance_weighted")
CREDIT_SHAPLEY, CREDIT_EQUAL, CREDIT_DISTANCE = range(3)
CREDIT_CODES = {method: code for code, method in enumerate(CREDIT_METHODS)}
"""Method name -> the code :func:`credit_kernel` takes."""
MAX_EXACT_PLAYERS = 16
"""Largest player count enumerated exactly (``2^16`` coalitions, about 1 ms)."""


@njit(cache=True)
def pairwise_game_values(rewards: np.ndarray, interactions: np.ndarray) -> np.ndarray:
    """Value of every coalition of the pairwise game, indexed by bitmask.

    ``v(c) = sum_{i in c} R_i + sum_{i < j in c} w_ij``; coalition ``c`` is the bitmask with
    bit ``i`` set for each member ``i``. Built incrementally: ``v(c)`` is ``v`` of ``c``
    without its lowest member ``b``, plus ``R_b`` and ``b``'s interactions with the rest.

    Args:
        rewards: ``[N]`` individual values ``R_i``.
        interactions: ``[N, N]`` symmetric interaction terms ``w_ij`` (upper triangle read).

    Returns:
        ``[2^N]`` float64 coalition values, ``v(empty) = 0``.
    """
    n = rewards.shape[0]
    values = np.zeros(1 << n)
    for mask in range(1, 1 << n):
        rest = mask & (mask - 1)
        low = mask ^ rest
        b = 0
        while (low >> b) != 1:
            b += 1
        value = values[rest] + rewards[b]
        for j in range(b + 1, n):
            if (rest >> j) & 1:
                value += interactions[b, j]
        values[mask] = value
    return values


@njit(cache=True)
def shapley_from_values(values: np.ndarray, n: int) -> np.ndarray:
    """Exact Shapley value of an ``n``-player game given by its coalition value table.

    ``phi_i = sum_{c not containing i} |c|! (n - 1 - |c|)! / n! * (v(c + i) - v(c))``, the
    average marginal contribution of ``i`` over all join orders; ``O(2^n n)``.

    Args:
        values: ``[2^n]`` coalition values indexed by bitmask (any game, not only pairwise).
        n: number of players.

    Returns:
        ``[n]`` float64 Shapley values.
    """
    size = 1 << n
    weights = np.empty(max(n, 1))
    weights[0] = 1.0 / max(n, 1)
    for k in range(1, n):
        weights[k] = weights[k - 1] * k / (n - k)
    members = np.zeros(size, dtype=np.int64)
    for mask in range(1, size):
        members[mask] = members[mask >> 1] + (mask & 1)
    phi = np.zeros(n)
    for mask in range(size - 1):
        wk = weights[members[mask]]
        base = values[mask]
        for i in range(n):
            if not (mask >> i) & 1:
                phi[i] += wk * (values[mask | (1 << i)] - base)
    return phi


def pairwise_shapley(rewards: np.ndarray, interactions: np.ndarray) -> np.ndarray:
    """Closed-form Shapley value of the pairwise game: ``phi_i = R_i + 1/2 sum_j w_ij``.

    Args:
        rewards: ``[N]`` individual values.
        interactions: ``[N, N]`` symmetric interaction terms, zero diagonal.

    Returns:
        ``[N]`` float64 Shapley values.
    """
    return np.asarray(rewards, dtype=np.float64) + 0.5 * np.asarray(interactions).sum(axis=1)


@njit(cache=True)
def credit_kernel(rewards: np.ndarray, interactions: np.ndarray, method: int,
                  distances: np.ndarray, distance_floor: float) -> np.ndarray:
    """:func:`allocate` in numba for the look-ahead, the method given by its code.

    Shapley in its closed form ``phi_i = R_i + 1/2 sum_j w_ij`` (exact for the pairwise game;
    the tests check it against the enumeration of :func:`credit`).

    Args:
        rewards: ``[N]`` individual values ``R_i`` [-].
        interactions: ``[N, N]`` symmetric pair terms, zero diagonal [-].
        method: :data:`CREDIT_SHAPLEY`, :data:`CREDIT_EQUAL` or :data:`CREDIT_DISTANCE`.
        distances: ``[N]`` distance of each player to the interaction [m] (read only by
            ``CREDIT_DISTANCE``).
        distance_floor: distances below this count as this [m].

    Returns:
        ``[N]`` float64 credits summing to ``v(N)``.
    """
    n = rewards.shape[0]
    out = np.empty(n)
    if n == 0:
        return out
    if method == CREDIT_SHAPLEY:
        for i in range(n):
            out[i] = rewards[i] + 0.5 * interactions[i].sum()
        return out
    total = rewards.sum() + 0.5 * interactions.sum()
    if method == CREDIT_EQUAL:
        out[:] = total / n
        return out
    inverse_sum = 0.0
    for i in range(n):
        out[i] = 1.0 / max(distances[i], distance_floor)
        inverse_sum += out[i]
    for i in range(n):
        out[i] *= total / inverse_sum
    return out


def grand_coalition_value(rewards: np.ndarray, interactions: np.ndarray) -> float:
    """``v(N) = sum_i R_i + sum_{i < j} w_ij`` of the pairwise game (symmetric ``w``)."""
    return float(np.sum(rewards) + 0.5 * np.sum(interactions))


@njit(cache=True)
def _game_error(rewards: np.ndarray, interactions: np.ndarray) -> int:
    """0 for a valid pairwise game, 1 for a non-finite entry, 2 for an asymmetric ``w``."""
    n = rewards.shape[0]
    for i in range(n):
        if not math.isfinite(rewards[i]):
            return 1
        if interactions[i, i] != 0.0:
            return 2
        for j in range(i + 1, n):
            if not math.isfinite(interactions[i, j]):
                return 1
            if interactions[i, j] != interactions[j, i]:
                return 2
    return 0


def _checked(rewards: np.ndarray, interactions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = np.ascontiguousarray(rewards, dtype=np.float64)
    w = np.ascontiguousarray(interactions, dtype=np.float64)
    if r.ndim != 1:
        raise ValueError(f"rewards must be 1-D [N], got shape {r.shape}")
    n = r.shape[0]
    if w.shape != (n, n):
        raise ValueError(f"interactions must be [N, N] = [{n}, {n}], got shape {w.shape}")
    error = _game_error(r, w)
    if error == 1:
        raise ValueError("rewards and interactions must be finite (cap -inf penalties first)")
    if error == 2:
        raise ValueError("interactions must be symmetric with a zero diagonal")
    return r, w


def credit(rewards: np.ndarray, interactions: np.ndarray, method: str = "shapley",
           distances: np.ndarray | None = None, distance_floor: float = 1.0) -> np.ndarray:
    """Each CAV's credit: its share of the pairwise game's grand-coalition value.

    Args:
        rewards: ``[N]`` individual values ``R_i`` (the cooperative rewards) [-].
        interactions: ``[N, N]`` symmetric pair terms ``w_ij``, zero diagonal [-].
        method: ``"shapley"``, ``"equal"`` or ``"distance_weighted"`` (module docstring).
        distances: ``[N]`` distance of each CAV to the interaction [m]; required for
            ``"distance_weighted"``, ignored otherwise.
        distance_floor: distances below this count as this, so shares stay finite [m].

    Returns:
        ``[N]`` float64 credits summing to ``v(N)`` (to rounding).

    Raises:
        ValueError: unknown method, bad shapes, non-finite values, an asymmetric ``w``, or
            missing, negative or infinite distances for ``"distance_weighted"``.
    """
    if method not in CREDIT_METHODS:
        raise ValueError(f"unknown credit method {method!r}; expected one of {CREDIT_METHODS}")
    r, w = _checked(rewards, interactions)
    return allocate(r, w, method, distances, distance_floor)


def allocate(rewards: np.ndarray, interactions: np.ndarray, method: str,
             distances: np.ndarray | None = None, distance_floor: float = 1.0) -> np.ndarray:
    """:func:`credit` without the checks of the game, for callers that build it valid.

    ``rewards`` and ``interactions`` must be contiguous float64, finite, ``w`` symmetric
    with a zero diagonal and ``method`` one of :data:`CREDIT_METHODS`; the distances are
    still checked. Arguments and result as in :func:`credit`.
    """
    n = rewards.shape[0]
    if n == 0:
        return np.zeros(0)
    if method == "shapley":
        if n > MAX_EXACT_PLAYERS:
            return pairwise_shapley(rewards, interactions)
        return shapley_from_values(pairwise_game_values(rewards, interactions), n)
    total = grand_coalition_value(rewards, interactions)
    if method == "equal":
        return np.full(n, total / n)
    if distances is None:
        raise ValueError("method 'distance_weighted' needs distances [N]")
    d = np.asarray(distances, dtype=np.float64)
    if d.shape != (n,) or not (np.isfinite(d).all() and np.all(d >= 0.0)):
        raise ValueError(f"distances must be [N] = [{n}] finite numbers >= 0, got {d!r}")
    if not distance_floor > 0.0:
        raise ValueError(f"distance_floor must be > 0, got {distance_floor!r}")
    inverse = 1.0 / np.maximum(d, distance_floor)
    return total * inverse / inverse.sum()
