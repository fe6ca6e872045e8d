import pytest

from roundabout_env.config import DynamicsConfig, HdvConfig, Params, apply_overrides
from roundabout_env.scenarios import make_params


def test_unknown_override_names_the_key():
    with pytest.raises(ValueError, match="time_limt"):
        make_params("case2", time_limt=30)


def test_bad_value_names_the_field():
    with pytest.raises(ValueError, match="dt"):
        DynamicsConfig(dt=-0.1)
    with pytest.raises(ValueError, match="noise_model"):
        make_params("case2", noise_model="gaussian")
    with pytest.raises(ValueError, match="n_cav"):
        make_params("case2", n_cav=-1)
    with pytest.raises(ValueError, match="time_limit"):
        make_params("case2", time_limit="long")
    with pytest.raises(ValueError, match="v_des"):
        DynamicsConfig(v_des=12.0)


def test_unknown_scenario():
    with pytest.raises(ValueError, match="unknown scenario 'case9'"):
        make_params("case9")


def test_overrides_reach_their_group():
    p = apply_overrides(Params(), {"time_limit": 30.0, "noise_model": "none", "dt": 0.1})
    assert p.scenario.time_limit == 30.0
    assert p.hdv.noise_model == "none"
    assert p.dynamics.dt == 0.1
    assert p.hdv == HdvConfig(noise_model="none")


def test_params_hashable_and_cached():
    p = make_params("case1")
    assert hash(p) == hash(make_params("case1"))
    assert p.kernel is p.kernel
    assert p.geometry is p.geometry
