import json

import numpy as np
import pytest
from conftest import collides_when_held, place
from pettingzoo.test import parallel_api_test
from test_mcts import snapshot_of

import planners
from baselines.random_policy import RandomPlanner
from baselines.shielded_env import INFO_KEY, ShieldedParallelEnv, shielded_parallel_env
from planners.shield import SafetyShield, ShieldConfig, ShieldPlanner
from roundabout_bench.runner import StatsTally
from roundabout_bench.summary import summary_row
from roundabout_env.actions import discrete_action
from roundabout_env.env import Snapshot
from roundabout_env.episode import run_episode
from roundabout_env.geometry import ENTRY_LINE
from roundabout_env.scenarios import make_params
from roundabout_env.state import F_V, WorldState

THROTTLE = discrete_action(4, 0)  # +a_max, keep lane
KEEP = discrete_action(2, 0)
BRAKE = discrete_action(0, 0)


@pytest.fixture(scope="module")
def single():
    return make_params("single", noise_model="none")


def behind(params, gap_s: float, leader_speed: float = 0.0) -> WorldState:
    """A CAV at 6 m/s on the right entry lane of arm 0, an HDV ``gap_s`` metres ahead."""
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=10.0, speed=6.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=10.0 + gap_s,
          speed=leader_speed, is_cav=False)
    return st


def test_full_throttle_into_a_stopped_car_is_replaced_and_braking_is_kept(single):
    st = behind(single, 16.0)
    assert collides_when_held(st, single, THROTTLE, 15)
    shield = SafetyShield()
    snap = snapshot_of(st, single)
    unsafe = shield.filter({"cav_0": THROTTLE}, snap)
    replaced = unsafe.actions["cav_0"]
    assert unsafe.intervened == {"cav_0"} and not unsafe.forced
    assert replaced != THROTTLE and not collides_when_held(st, single, replaced, 15)
    kept = shield.filter({"cav_0": BRAKE}, snap)
    assert kept.actions == {"cav_0": BRAKE} and not kept.intervened and not kept.forced


def test_a_safe_proposal_on_a_free_road_is_kept_and_a_refused_lane_change_is_not(single):
    st = behind(single, 50.0, leader_speed=6.0)
    shield = SafetyShield()
    snap = snapshot_of(st, single)
    for action in range(5, 10):  # every acceleration, keep lane
        assert shield.filter({"cav_0": action}, snap).actions == {"cav_0": action}
    # LC refuses lane changes off the ring: the shield replaces them by the same acceleration
    out = shield.filter({"cav_0": discrete_action(3, 1)}, snap)
    assert out.actions == {"cav_0": discrete_action(3, 0)} and out.intervened == {"cav_0"}


def test_when_nothing_is_safe_the_least_risky_action_is_forced(single):
    st = behind(single, 12.0)
    assert all(collides_when_held(st, single, a, 8) for a in (KEEP, THROTTLE))
    out = SafetyShield().filter({"cav_0": THROTTLE}, snapshot_of(st, single))
    assert out.forced == {"cav_0"} and out.actions == {"cav_0": BRAKE}


def test_continuous_proposals_map_to_the_nearest_discrete_action(single):
    st = behind(single, 16.0)
    base = snapshot_of(st, single)
    snap = Snapshot(base.state, base.params, base.agents, base.agent_slots, "continuous",
                    base.indicators)
    shield = SafetyShield()
    gentle = np.array([-2.9, 0.01, 0.2], dtype=np.float32)  # nearest: brake, keep lane
    out = shield.filter({"cav_0": gentle}, snap)
    assert out.actions["cav_0"] is gentle and not out.intervened
    out = shield.filter({"cav_0": np.array([2.8, 0.0, 0.0], dtype=np.float32)}, snap)
    assert out.intervened == {"cav_0"}
    replaced = out.actions["cav_0"]
    assert replaced.shape == (3,) and replaced[0] < 2.8


def test_later_agents_are_validated_with_the_earlier_agents_final_actions(single):
    """cav_1 at 8 m/s, 8 m behind cav_0 (6 m/s), proposes full throttle: how much of it the
    shield lets through depends on what cav_0 finally does (joint, in slot order)."""
    st = WorldState.empty(2)
    place(st, 0, single, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=18.0, speed=6.0,
          is_cav=True, agent=0)
    place(st, 1, single, stage=ENTRY_LINE, arm_in=0, arm_out=2, lane=1, s=10.0, speed=8.0,
          is_cav=True, agent=1)
    snap = snapshot_of(st, single, n_agents=2)
    shield = SafetyShield()
    fast = shield.filter({"cav_0": THROTTLE, "cav_1": THROTTLE}, snap)
    slow = shield.filter({"cav_0": KEEP, "cav_1": THROTTLE}, snap)
    assert fast.actions["cav_0"] == THROTTLE and slow.actions["cav_0"] == KEEP
    assert fast.intervened == slow.intervened == {"cav_1"}
    assert slow.actions["cav_1"] < fast.actions["cav_1"] < THROTTLE  # less room, less accel


@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_the_shielded_env_passes_the_parallel_api_test(action_type):
    parallel_api_test(shielded_parallel_env("case2", action_type=action_type), num_cycles=40)


def test_the_shielded_env_replaces_unsafe_actions_and_reports_it():
    env = shielded_parallel_env("case2")
    assert isinstance(env, ShieldedParallelEnv)
    _, infos = env.reset(seed=3)
    assert all(info[INFO_KEY] is False for info in infos.values())
    flagged = 0
    while env.agents:
        agents = list(env.agents)
        speeds = {a: env.world.f[F_V, env.snapshot().slot(a)] for a in agents}
        _, _, _, _, infos = env.step(dict.fromkeys(agents, THROTTLE))
        for a in agents:
            assert infos[a][INFO_KEY] == (a in env.last_interventions)
            if not infos[a][INFO_KEY] and infos[a]["status"] == "active":
                # a kept full throttle: the speed went up (or is at v_max)
                assert infos[a]["speed"] > speeds[a] or speeds[a] >= 9.9
        flagged += sum(infos[a][INFO_KEY] for a in agents)
    assert flagged > 0
    env.reset(seed=3)
    with pytest.raises(ValueError, match="missing actions"):
        env.step({})


def test_ppo_plus_shield_runs_an_episode_and_reports_its_statistics():
    planner = planners.make("ppo+shield")
    assert isinstance(planner, ShieldPlanner) and planner.name == "ppo+shield"
    assert isinstance(planner, planners.Planner)
    tally = StatsTally(planner)
    result = run_episode("case2", tally, seed=1)
    stats = planner.last_stats
    assert {"wall_time_s", "interventions", "agents", "forced_agents",
            "inner_wall_time_s"} <= set(stats)
    assert 0 <= stats["interventions"] <= stats["agents"]
    assert tally.totals["agents"] >= len(result.decision_times)
    assert 0 < tally.totals["interventions"] < tally.totals["agents"]  # PPO is corrected
    again = planners.make("shield", inner="ppo")
    again_result = run_episode("case2", again, seed=1)
    assert again_result.metrics == result.metrics  # the same planner, deterministic


def test_shield_wraps_any_planner_with_the_inner_overrides():
    planner = planners.make("mcts-d8+shield", iterations=5)
    assert planner.inner.config.iterations == 5 and planner.name == "mcts-d8+shield"
    assert planners.is_known("idm+shield") and planners.is_known("idm+shield+shield")
    assert not planners.is_known("nope+shield") and "idm+shield" not in planners.names()
    idm = run_episode("case2", planners.make("idm"), seed=2)
    shielded = run_episode("case2", planners.make("idm+shield"), seed=2,
                           action_type="continuous")
    assert shielded.metrics["cav_exit_share"] >= idm.metrics["cav_exit_share"] - 0.25
    rand = ShieldPlanner(RandomPlanner(), shield_config=ShieldConfig(recovery_steps=5))
    assert rand.name == "random+shield"
    assert run_episode("case2", rand, seed=2).metrics["cav_collision"] is not None


def test_simulate_accepts_a_shielded_planner(capsys):
    from scripts.simulate import main

    main(["--planner", "idm+shield", "--episodes", "1", "--scenario", "case2"])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["planner"] == "idm+shield" and summary["episodes"] == 1


def test_unknown_or_missing_inner_planner_is_a_clear_error():
    with pytest.raises(ValueError, match=r"unknown inner planner 'nosuch' of the shield"):
        planners.make("shield", inner="nosuch")
    with pytest.raises(ValueError, match=r"unknown inner planner 'nosuch'"):
        planners.make("nosuch+shield")
    with pytest.raises(ValueError, match="needs an inner planner"):
        planners.make("shield")
    with pytest.raises(ValueError, match="need an inner planner given by name"):
        ShieldPlanner(RandomPlanner(), iterations=3)
    with pytest.raises(ValueError, match="recovery_steps"):
        ShieldConfig(recovery_steps=-1)
    with pytest.raises(ValueError, match="fallback_horizon"):
        ShieldConfig(fallback_horizon=0)
    with pytest.raises(ValueError, match=r"contains '\+'"):
        planners.register("a+b", RandomPlanner)


def test_the_shield_refuses_malformed_actions(single):
    snap = snapshot_of(behind(single, 50.0, 6.0), single)
    with pytest.raises(ValueError, match="one action per live agent"):
        SafetyShield().filter({}, snap)
    with pytest.raises(ValueError, match="invalid action 15"):
        SafetyShield().filter({"cav_0": 15}, snap)


def test_the_summary_reports_the_intervention_share():
    def record(interventions, agents):
        metrics = {"cav_collision": False, "pet_cav": {"events": 0, "violations": 0},
                   "per_cav": [], "collisions": {"C2C": 0, "C2H": 0, "H2H": 0},
                   "duration": 10.0, "n_vehicles": 1, "n_exited": 1}
        return {"error": None, "metrics": metrics,
                "cav_speed": {"n": 1, "sum": 5.0, "sum_sq": 25.0},
                "cav_deviation": {"n": 1, "sum": 0.0, "sum_sq": 0.0},
                "decision_counts": {"interventions": interventions, "forced_agents": 1.0,
                                    "agents": agents}}

    row = summary_row(("ppo+shield", "case2", "default"), [record(3.0, 10.0), record(1.0, 30.0)])
    assert row["intervention_share"] == pytest.approx(0.1)
    assert row["forced_share"] == pytest.approx(0.05)
    plain = record(0.0, 0.0)
    plain["decision_counts"] = {}
    assert summary_row(("ppo", "case2", "default"), [plain])["intervention_share"] is None
    assert summary_row(("ppo", "case2", "default"), [plain])["forced_share"] is None
    mcts = record(0.0, 40.0)  # the MCTS reports agents with no safe action, no interventions
    del mcts["decision_counts"]["interventions"]
    row = summary_row(("mcts-d8", "case2", "default"), [mcts, mcts])
    assert row["intervention_share"] is None
    assert row["forced_share"] == pytest.approx(2.0 / 80.0)
