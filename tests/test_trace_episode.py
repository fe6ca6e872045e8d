"""scripts/trace_episode.py: the traffic of one episode, line by line."""

import numpy as np
import pytest
from conftest import place, place_oncoming_pair

from roundabout_env.env import Snapshot
from roundabout_env.geometry import ENTRY_ARC, ENTRY_LINE, RING, SEG_LEN, seg_id
from roundabout_env.safety import assess
from roundabout_env.state import F_X, F_Y, WorldState
from scripts.trace_episode import NoSafePairTally, main, pair_kind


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


def _scene(params):
    """CAV 0 on the inner ring lane with an HDV 5 m ahead in its lane (0.5 m bumper to
    bumper) and one abreast on the outer lane; HDVs on arm 1's inner entry line and arc."""
    st = WorldState.empty(5)
    place(st, 0, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0, speed=5.0,
          is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=25.0, speed=5.0,
          is_cav=False)
    place(st, 2, params, stage=RING, arm_in=0, arm_out=2, lane=1, s=24.0,
          speed=5.0, is_cav=False)
    place(st, 3, params, stage=ENTRY_LINE, arm_in=1, arm_out=3, lane=0, s=10.0, speed=3.0,
          is_cav=False)
    place(st, 4, params, stage=ENTRY_ARC, arm_in=1, arm_out=3, lane=0, s=2.0, speed=3.0,
          is_cav=False)
    return st


def test_pair_kinds_by_section_and_lane(params):
    st = _scene(params)
    assert pair_kind(st.i, 0, 1) == "same lane"
    assert pair_kind(st.i, 0, 2) == "parallel lanes"
    assert pair_kind(st.i, 0, 3) == "merge or crossing"
    assert pair_kind(st.i, 3, 4) == "same lane"  # one lane: the entry line, then its arc


def test_no_safe_pair_tally_counts_the_riskiest_pair_of_each_unsafe_decision(params):
    st = _scene(params)
    snap = Snapshot(st.frozen(), params, ("cav_0",), np.array([0]), "discrete",
                    np.zeros(st.n, dtype=bool))
    report = assess(snap)
    mine = np.flatnonzero((report.i == 0) | (report.j == 0))
    ratio = report.q[mine] / report.threshold[mine]
    riskiest = mine[np.argmax(ratio)]
    assert ratio.max() > 1.0 and 1 in (report.i[riskiest], report.j[riskiest])
    tally = NoSafePairTally()
    tally.add(snap, {"cav_0": True})  # a safe decision: nothing counted
    assert sum(len(r) for r in tally.rows.values()) == 0
    tally.add(snap, {"cav_0": False})
    assert tally.rows["same lane"] == [(1.0, float(report.d[riskiest]),
                                        float(report.d_safe[riskiest]))]
    lone = WorldState.empty(1)
    place(lone, 0, params, stage=RING, arm_in=0, arm_out=2, lane=0, s=20.0, speed=5.0,
          is_cav=True, agent=0)
    tally.add(Snapshot(lone.frozen(), params, ("cav_0",), np.array([0]), "discrete",
                       np.zeros(1, dtype=bool)), {"cav_0": False})
    assert len(tally.rows["none over threshold"]) == 1
    table = {line[:19].strip(): line[19:].split() for line in tally.lines()[1:]}
    assert table["same lane"][:3] == ["1", "50.0", "100.0"]
    assert table["none over threshold"] == ["1", "50.0"]
    assert table["parallel lanes"] == ["0", "0.0"]


def test_a_merging_pair_is_counted_with_its_stages(params):
    """A CAV at the end of arm 0's outer entry arc, an HDV on the outer ring lane 8 m before
    its merge point: the riskiest pair is a merge, CAV on the entry arc, HDV on the ring."""
    geo = params.geometry
    st = WorldState.empty(2)
    place(st, 0, params, stage=ENTRY_ARC, arm_in=0, arm_out=2, lane=1,
          s=geo.seg[seg_id(ENTRY_ARC, 0, 1), SEG_LEN] - 1.0, speed=4.0, is_cav=True, agent=0)
    place(st, 1, params, stage=RING, arm_in=3, arm_out=2, lane=1,
          s=24.0 * geo.merge_theta[0, 1] - 8.0, speed=5.0, is_cav=False)
    tally = NoSafePairTally()
    tally.add(Snapshot(st.frozen(), params, ("cav_0",), np.array([0]), "discrete",
                       np.zeros(2, dtype=bool)), {"cav_0": False})
    assert len(tally.rows["merge or crossing"]) == 1
    assert tally.crossing_stages == {("entry arc", "ring", ""): 1}
    assert "  entry arc / ring             1  100.0" in tally.lines()
    assert "  on one arm (=)            0    0.0" in tally.lines()
    assert 0.0 < tally.rows["merge or crossing"][0][1] < 5.0  # d [m]: close, not touching


def test_an_oncoming_car_on_the_same_arm_is_counted_as_such(params):
    """A CAV on arm 0's left entry lane and an HDV leaving on its left exit lane, abreast
    (4 m centre to centre, opposite ways): flagged, and counted as one arm's pair."""
    st = WorldState.empty(2)
    place_oncoming_pair(st, params)
    assert st.f[F_X, 0] == pytest.approx(st.f[F_X, 1])
    assert abs(st.f[F_Y, 0] - st.f[F_Y, 1]) == pytest.approx(4.0)
    snap = Snapshot(st.frozen(), params, ("cav_0",), np.array([0]), "discrete",
                    np.zeros(2, dtype=bool))
    report = assess(snap)
    # Table II: max(d_min, 0.5 s x 2 m/s) (1 + 0.5 x 2 / 6) (1 + 0.5 pi / pi), one lane index,
    # no zone; the sides 4 - 1.8 m apart.
    assert report.d[0] == pytest.approx(2.2)
    assert report.d_safe[0] == pytest.approx(2.0 * (1.0 + 0.5 * 2.0 / 6.0) * 1.5)  # 3.5 m
    assert report.q[0] > report.threshold[0]
    tally = NoSafePairTally()
    tally.add(snap, {"cav_0": False})
    assert tally.crossing_stages == {("entry line", "exit line", "="): 1}
    assert "  on one arm (=)            1  100.0" in tally.lines()


def test_repeated_episodes_are_tallied_together_per_cav(capsys):
    """Two Case 1 episodes of 1 s: each prints its own lines; the stage table counts the
    eight CAVs of both (an agent name of one episode is not the same CAV in the next), so
    each of the two starting stages still has 0.5 s per CAV."""
    main(["--scenario", "case1", "--until", "1.0", "--every", "1.0", "--episode", "0",
          "--episode", "3", "--stages"])
    lines = capsys.readouterr().out.splitlines()
    assert [line for line in lines if line.startswith("episode")] == ["episode 0", "episode 3"]
    table = lines[lines.index("stage       s/CAV stand%  m/s nosafe%") + 1:]
    cells = {row.rsplit(maxsplit=4)[0]: row.rsplit(maxsplit=4)[1] for row in table}
    assert cells["entry line"] == cells["ring"] == "0.5"
