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


def test_stages_say_where_the_cavs_spent_their_time(capsys):
    """Case 1 starts two of its four CAVs on their entry lines and two on the ring (its
    arrivals meet circulating vehicles), so over the first second each stage has 2 CAV-s of
    the 4 CAVs, 0.5 s per CAV, none standing; the MCTS reports a safety verdict for every
    decision (the four far apart, every one safe), `idm` none; a stage without a CAV step has
    none either."""
    for planner, verdict in (("mcts-d8", "0.0"), ("idm", "n/a")):
        main(["--planner", planner, "--scenario", "case1", "--until", "1.0", "--stages"])
        lines = capsys.readouterr().out.splitlines()
        table = lines[lines.index("stage       s/CAV stand%  m/s nosafe%") + 1:]
        names = [row.rsplit(maxsplit=4)[0] for row in table]
        assert names == ["entry line", "entry arc", "ring", "exit arc", "exit line"]
        cells = {name: row.rsplit(maxsplit=4)[1:] for name, row in zip(names, table, strict=True)}
        for name in ("entry line", "ring"):
            assert cells[name][:2] == ["0.5", "0.0"] and float(cells[name][2]) > 4.0
            assert cells[name][3] == verdict
        for name in ("entry arc", "exit arc", "exit line"):
            assert cells[name] == ["0.0", "0.0", "0.00", "n/a"]
