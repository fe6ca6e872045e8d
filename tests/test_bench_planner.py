import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _bench(*args):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_speed.py"), "planner",
                           *args], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_planner_latency_json_for_the_mcts():
    out = _bench("--planner", "mcts-d8", "--n-cav", "2", "--n-hdv", "1", "--decisions", "4",
                 "--iterations", "5")
    assert out["planner"] == "mcts-d8" and out["n_cav"] == 2 and out["decisions"] == 4
    assert 0 < out["median_ms"] <= out["p95_ms"] <= out["max_ms"]
    assert out["iterations_per_s"] > 0 and 0.0 <= out["pruned_share_mean"] <= 1.0
    slow, fast = out["slowest_tenth"], out["fastest_half"]
    assert fast["mean_ms"] <= out["median_ms"] <= slow["mean_ms"] <= out["max_ms"]
    assert slow["expanded_mean"] >= 1 and 0.0 <= slow["pruned_share_mean"] <= 1.0
    assert 0.0 <= fast["forced_agents_mean"] <= 2.0


def test_planner_latency_sweep_and_bad_input():
    out = _bench("--planner", "idm", "--sweep", "--max-cav", "2", "--n-hdv", "0",
                 "--decisions", "2")
    assert [row["n_cav"] for row in out["sweep"]] == [1, 2]
    assert "slowest_tenth" not in out["sweep"][0]  # no search load for a rule
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_speed.py"), "planner",
                           "--planner", "nope"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "unknown --planner 'nope'" in proc.stderr
