"""scripts/trace_episode.py: the traffic of one episode, line by line."""

import pytest

from scripts.trace_episode import main


def test_prints_the_traffic_every_interval(capsys):
    main(["--scenario", "case1", "--until", "1.0", "--every", "0.4"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["t", "road", "stand", "exit", "coll"]
    rows = [[float(x) for x in line.split()] for line in lines[1:]]
    # t = 0, 0.4, 0.8, then the last state at 1.0; Case 1's four CAVs all on the road.
    assert [r[0] for r in rows] == pytest.approx([0.0, 0.4, 0.8, 1.0])
    assert all(r[1:] == [4, 0, 0, 0] for r in rows)


@pytest.mark.parametrize("argv, message", [
    (["--option", "foo=1"], "--option: "),
    (["--every", "0"], "--every must be > 0"),
    (["--scenario", "hdv_only"], "has no CAV"),
])
def test_bad_arguments_are_refused_by_name(argv, message):
    with pytest.raises(SystemExit, match=message):
        main(argv)


def test_a_pair_without_a_value_is_refused_naming_the_flag(capsys):
    with pytest.raises(SystemExit):
        main(["--override", "flow"])
    assert "argument --override: expected KEY=VALUE, got 'flow'" in capsys.readouterr().err
