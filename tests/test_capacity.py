"""The capacity scenario (saturated entries against a Poisson conflicting flow), its
measurement and the HCM 2010 curve it is compared with."""

from __future__ import annotations

import math

import numpy as np
import pytest

from roundabout_bench.capacity import hcm2010_two_lane, measure_capacity
from roundabout_env.config import ScenarioConfig
from roundabout_env.scenarios import initial_state, make_params, refill_saturated
from roundabout_env.state import ACTIVE, I_ARM_IN, I_LANE, I_STATUS, WAITING


def test_hcm2010_two_lane_values():
    left, right = hcm2010_two_lane(0.0)
    assert left == right == 1130.0
    left, right = hcm2010_two_lane(1000.0)
    assert left == pytest.approx(1130.0 * math.exp(-0.75)) and right == pytest.approx(
        1130.0 * math.exp(-0.7))


def test_refill_keeps_one_vehicle_waiting_per_saturated_lane():
    params = make_params("capacity", conflict_flow=0.0)
    rng = np.random.default_rng(0)
    st = initial_state(params, rng)  # one vehicle per lane, let in at once
    assert np.sum(st.i[I_STATUS] == ACTIVE) == 2
    for _ in range(2):  # the second call adds nothing: each lane has a vehicle waiting
        refill_saturated(st, params, rng)
        for lane in (0, 1):
            sel = (st.i[I_ARM_IN] == 0) & (st.i[I_LANE] == lane)
            assert np.sum(sel & (st.i[I_STATUS] == WAITING)) == 1


def test_capacity_measurement_short_run():
    res = measure_capacity(600.0, 0, warmup=30.0, duration=120.0)
    assert res["entry_left"] > 0 and res["entry_right"] > 0
    assert res["entry_total"] == pytest.approx(res["entry_left"] + res["entry_right"])
    assert 300.0 < res["circulating"] < 900.0
    assert res == measure_capacity(600.0, 0, warmup=30.0, duration=120.0)  # reproducible


def test_the_critical_gap_binds_on_the_entry_flow():
    """Short gaps let more vehicles in than long ones, seed by seed (common random numbers):
    the gap acceptance's critical headway, not only its clearing condition, sets the entry
    flow at about 600 veh/h circulating."""
    def flows(crit_gap_min: float, crit_gap_max: float) -> np.ndarray:
        return np.array([measure_capacity(600.0, seed, warmup=60.0, duration=600.0,
                                          crit_gap_min=crit_gap_min,
                                          crit_gap_max=crit_gap_max)["entry_total"]
                         for seed in range(4)])

    short, long = flows(2.0, 3.0), flows(5.0, 6.0)
    assert np.all(short > long)
    assert short.mean() > 1.05 * long.mean()


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"saturated_arms": (4,)}, "saturated_arms"), ({"saturated_arms": [0]}, "saturated_arms"),
    ({"saturated_arms": (0, 0)}, "saturated_arms"),
    ({"saturated_arms": (0,), "n_cav": 1}, "saturated_arms"),
    ({"saturated_arms": (0, 1), "conflict_flow": 100.0}, "conflict_flow"),
    ({"conflict_flow": -1.0}, "conflict_flow")])
def test_capacity_scenario_validated(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ScenarioConfig(**{"n_cav": 0, "n_hdv": 0, **kwargs})
