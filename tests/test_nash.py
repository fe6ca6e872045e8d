import itertools

import numpy as np
import pytest

import planners
from baselines.nash import (
    NashPlanner,
    iterated_best_response,
    profile_regret,
    pure_equilibria,
    regret,
    solve_exhaustive,
)
from tests.conftest import run_planner_steps


def brute_force_equilibria(table):
    """Pure NE by the definition: no player gains by a unilateral deviation."""
    n = table.shape[0]
    sizes = table.shape[1:]
    out = []
    for prof in itertools.product(*[range(s) for s in sizes]):
        stable = True
        for i in range(n):
            for dev in range(sizes[i]):
                alt = list(prof)
                alt[i] = dev
                if table[(i, *alt)] > table[(i, *prof)] + 1e-12:
                    stable = False
        if stable:
            out.append(prof)
    return out


def brute_force_regret(table, prof):
    n = table.shape[0]
    best = 0.0
    for i in range(n):
        alts = [table[(i, *prof[:i], d, *prof[i + 1:])] for d in range(table.shape[1 + i])]
        best = max(best, max(alts) - table[(i, *prof)])
    return best


def bimatrix(rows):
    """Payoff table ``[2, n, m]`` from rows of ``(u0, u1)`` pairs."""
    arr = np.array(rows, dtype=float)  # [n, m, 2]
    return np.moveaxis(arr, -1, 0)


def test_prisoners_dilemma_unique_equilibrium():
    # Actions: 0 cooperate, 1 defect.
    table = bimatrix([[(3, 3), (0, 5)], [(5, 0), (1, 1)]])
    assert pure_equilibria(table) == brute_force_equilibria(table) == [(1, 1)]
    profile, stats = solve_exhaustive(table)
    assert profile == (1, 1)
    assert stats == {"equilibrium": 1.0, "n_equilibria": 1.0, "regret": 0.0}


def test_coordination_game_picks_the_best_total_equilibrium():
    table = bimatrix([[(2, 2), (0, 0)], [(0, 0), (3, 3)]])
    assert pure_equilibria(table) == brute_force_equilibria(table) == [(0, 0), (1, 1)]
    profile, stats = solve_exhaustive(table)
    assert profile == (1, 1) and stats["n_equilibria"] == 2.0


def test_matching_pennies_has_no_pure_equilibrium_least_regret_profile():
    table = bimatrix([[(1, -1), (-1, 1)], [(-1, 1), (1, -1)]])
    assert pure_equilibria(table) == brute_force_equilibria(table) == []
    profile, stats = solve_exhaustive(table)
    assert stats["equilibrium"] == 0.0 and stats["regret"] == pytest.approx(2.0)
    assert brute_force_regret(table, profile) == pytest.approx(2.0)
    np.testing.assert_allclose(regret(table), 2.0)


def test_profile_regret_is_the_tables_regret_at_that_profile_to_the_bit():
    table = np.random.default_rng(11).normal(size=(3, 4, 2, 5))
    full = regret(table)
    for prof in itertools.product(range(4), range(2), range(5)):
        assert profile_regret(table, prof) == full[prof]
        assert profile_regret(table, prof) == pytest.approx(brute_force_regret(table, prof))


def test_three_player_table_with_a_known_equilibrium():
    # Each player gets 1 for matching player 0's action, player 0 gets 2 if all match on 1.
    table = np.zeros((3, 2, 2, 2))
    for a in itertools.product(range(2), repeat=3):
        table[0][a] = 2.0 if a == (1, 1, 1) else (1.0 if a[1] == a[2] == a[0] else 0.0)
        table[1][a] = float(a[1] == a[0])
        table[2][a] = float(a[2] == a[0])
    assert pure_equilibria(table) == brute_force_equilibria(table) == [(0, 0, 0), (1, 1, 1)]
    assert solve_exhaustive(table)[0] == (1, 1, 1)


@pytest.mark.parametrize("seed", range(20))
def test_random_tables_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 2 + seed % 2
    sizes = rng.integers(2, 5, size=n)
    table = rng.integers(-3, 4, size=(n, *sizes)).astype(float)  # ties are common
    brute = brute_force_equilibria(table)
    assert pure_equilibria(table) == brute
    profile, stats = solve_exhaustive(table)
    if brute:
        totals = [table[(slice(None), *p)].sum() for p in brute]
        assert stats["equilibrium"] == 1.0 and profile in brute
        assert table[(slice(None), *profile)].sum() == max(totals)
    else:
        least = min(brute_force_regret(table, p)
                    for p in itertools.product(*[range(s) for s in sizes]))
        assert stats["equilibrium"] == 0.0
        assert stats["regret"] == pytest.approx(least)
        assert brute_force_regret(table, profile) == pytest.approx(least)


def test_iterated_best_response_finds_an_equilibrium_and_is_seeded():
    rng = np.random.default_rng(3)
    # A potential game (identical interests): best-response dynamics always converge.
    common = rng.normal(size=(4, 5, 3, 4))
    table = np.stack([common] * 4)
    p1, s1 = iterated_best_response(table, np.random.default_rng(7), 5, 50)
    p2, s2 = iterated_best_response(table, np.random.default_rng(7), 5, 50)
    assert p1 == p2 and s1 == s2
    assert s1["equilibrium"] == 1.0 and p1 in brute_force_equilibria(table)
    # Matching pennies: no equilibrium, the least regret of the visited profiles.
    pennies = bimatrix([[(1, -1), (-1, 1)], [(-1, 1), (1, -1)]])
    _, s3 = iterated_best_response(pennies, np.random.default_rng(0), 3, 10)
    assert s3["equilibrium"] == 0.0 and s3["regret"] == pytest.approx(2.0)


def test_bad_table_is_rejected():
    with pytest.raises(ValueError, match="payoff table"):
        pure_equilibria(np.zeros((3, 2, 2)))


def test_planner_valid_actions_deterministic_and_stats():
    p = planners.make("nash")
    assert isinstance(p, NashPlanner) and isinstance(p, planners.Planner)
    first = run_planner_steps(p)
    stats = p.last_stats
    for key in ("wall_time_s", "equilibrium", "regret", "n_rollouts", "n_profiles",
                "n_players", "exact_table", "exhaustive"):
        assert key in stats
    assert run_planner_steps(planners.make("nash")) == first


def test_planner_iterated_best_response_path():
    p = planners.make("nash", exhaustive_max_profiles=1, restarts=2)
    run_planner_steps(p, steps=3)
    assert p.last_stats["exhaustive"] == 0.0


def test_planner_continuous_actions():
    taken = run_planner_steps(planners.make("nash"), action_type="continuous", steps=3)
    assert all(np.asarray(a).shape == (3,) for step in taken for a in step.values())


def test_unknown_override():
    with pytest.raises(ValueError, match="unknown NashConfig keys"):
        planners.make("nash", restart=3)
