"""The verdicts (cross-checks, beam and speed goals) and the exit status they give."""

import math

import pytest

from caustic_bench import goals
from caustic_bench.config import SIZES, Goal
from caustic_bench.goals import (EXIT_BEAM_GOAL, EXIT_CROSS_CHECK, EXIT_OK, EXIT_SPEED_GOAL, CrossCheckVerdict,
                                 GoalVerdict, beam_goal_results, beam_met, cross_check_verdicts, exit_status,
                                 failure_messages, speed_goal_results, speed_met)
from caustic_bench.metrics import AT_MOST, INTERPOLATED, NO_RUNS, NOT_REACHED, Crossing, RatioBounds, summarize
from synthetic import fog_scene, full_scene


# ---- the exit status ----------------------------------------------------------------------------

OK_CHECK = CrossCheckVerdict("ring", "photons N=1e8", 0.02, 0.06)
BAD_CHECK = CrossCheckVerdict("ring", "photons N=1e8", 0.07, 0.06)
MET = GoalVerdict("ring", "rel_l1", 0.01, 5.0, "6.2", True)
UNMET = GoalVerdict("glass_sphere", "rel_l1", 0.01, 5.0, "3.1", False)
UNDETERMINED = GoalVerdict("ring", "rel_l1", 0.01, 5.0, ">= 2", None)
FAST = GoalVerdict("glass_sphere_fog", "rel_l1", 0.01, 10.0, "12", True)
SLOW = GoalVerdict("glass_sphere_fog", "rel_l1", 0.01, 10.0, "4.2", False)


def test_exit_status_values_are_the_documented_ones():
    assert (goals.EXIT_OK, goals.EXIT_CROSS_CHECK, goals.EXIT_ERROR, goals.EXIT_BEAM_GOAL,
            goals.EXIT_SPEED_GOAL) == (0, 1, 2, 3, 4)


@pytest.mark.parametrize("checks,beams,speed,status", [
    ([], [], [], EXIT_OK),
    ([OK_CHECK], [MET], [FAST], EXIT_OK),
    ([OK_CHECK], [UNDETERMINED], [], EXIT_OK),                   # undetermined does not fail
    ([OK_CHECK], [], [GoalVerdict("f", "rel_l1", 0.01, 10.0, ">= 3", None)], EXIT_OK),
    ([OK_CHECK, BAD_CHECK], [MET], [FAST], EXIT_CROSS_CHECK),   # one bad cross-check is enough
    ([OK_CHECK], [MET, UNMET], [FAST], EXIT_BEAM_GOAL),
    ([OK_CHECK], [MET], [SLOW], EXIT_SPEED_GOAL),
    # several failures at once: 1 wins over 3 and 4, 3 over 4
    ([BAD_CHECK], [UNMET], [SLOW], EXIT_CROSS_CHECK),
    ([BAD_CHECK], [], [SLOW], EXIT_CROSS_CHECK),
    ([OK_CHECK], [UNMET], [SLOW], EXIT_BEAM_GOAL),
])
def test_exit_status(checks, beams, speed, status):
    assert exit_status(checks, beams, speed) == status


def test_cross_check_within_tolerance():
    assert CrossCheckVerdict("s", "x", 0.06, 0.06).within        # at the tolerance: within
    assert not CrossCheckVerdict("s", "x", 0.0601, 0.06).within
    assert not CrossCheckVerdict("s", "x", math.nan, 0.06).within  # NaN fails
    assert exit_status([CrossCheckVerdict("s", "x", math.nan, 0.06)], [], []) == EXIT_CROSS_CHECK


def test_failure_messages_name_only_the_deciding_failures():
    assert failure_messages([OK_CHECK], [MET], [FAST]) == []
    assert failure_messages([BAD_CHECK, OK_CHECK], [UNMET], [SLOW]) == [
        "FAIL: ring: reference cross-check photons N=1e8 disagrees by 0.0700 rel L1, beyond the tolerance 0.06"]
    assert failure_messages([OK_CHECK], [UNMET, MET, UNDETERMINED], [SLOW]) == [
        "FAIL: glass_sphere: adaptive against uniform light image at 1% rel_l1: uniform / adaptive beams = 3.1, "
        "goal >= 5"]
    assert failure_messages([], [], [SLOW]) == [
        "FAIL: glass_sphere_fog: the baker against the photons at 1% rel_l1: photon time / baker time = 4.2, "
        "goal >= 10"]


# ---- goal verdicts from bounds and crossings --------------------------------------------------------

@pytest.mark.parametrize("ratio,met", [
    (RatioBounds(6.0, 6.0, "6"), True),
    (RatioBounds(5.0, 5.0, "5"), True),          # at the goal: met
    (RatioBounds(4.9, 4.9, "4.9"), False),
    (RatioBounds(6.0, None, ">= 6"), True),
    (RatioBounds(4.0, None, ">= 4"), None),      # a lower bound below the goal decides nothing
    (RatioBounds(None, 4.0, "<= 4"), False),
    (RatioBounds(None, 6.0, "<= 6"), None),
    (RatioBounds(None, None, "—"), None),
])
def test_beam_met(ratio, met):
    assert beam_met(ratio, 5.0) is met


@pytest.mark.parametrize("baker,photons,met", [
    (Crossing(1.0, INTERPOLATED), Crossing(12.0, INTERPOLATED), True),
    (Crossing(1.0, INTERPOLATED), Crossing(10.0, INTERPOLATED), True),     # at the goal
    (Crossing(1.0, INTERPOLATED), Crossing(9.0, INTERPOLATED), False),
    (Crossing(1.0, NOT_REACHED), Crossing(50.0, INTERPOLATED), False),     # the baker never reaches 1%
    (NO_RUNS, Crossing(50.0, INTERPOLATED), False),
    (Crossing(1.0, INTERPOLATED), NO_RUNS, False),
    (Crossing(1.0, INTERPOLATED), Crossing(12.0, NOT_REACHED), True),      # lower bound above the goal
    (Crossing(1.0, INTERPOLATED), Crossing(5.0, NOT_REACHED), None),       # lower bound below it
    (Crossing(1.0, AT_MOST), Crossing(12.0, INTERPOLATED), True),
    (Crossing(1.0, AT_MOST), Crossing(5.0, INTERPOLATED), None),
    (Crossing(1.0, INTERPOLATED), Crossing(5.0, AT_MOST), False),          # upper bound below the goal
    (Crossing(1.0, INTERPOLATED), Crossing(12.0, AT_MOST), None),
    (Crossing(1.0, AT_MOST), Crossing(5.0, AT_MOST), None),                # both bounds: nothing known
])
def test_speed_met(baker, photons, met):
    assert speed_met(baker, photons, 10.0) is met


# ---- verdicts of scene results -------------------------------------------------------------------------

def test_the_sizes_carry_the_issues_goals():
    assert SIZES["full"]["beam_goals"] == {"glass_sphere": Goal("rel_l1", 0.01, 5.0), "ring": Goal("rel_l1", 0.01, 5.0)}
    assert SIZES["fog"]["speed_goals"] == {"glass_sphere_fog": Goal("rel_l1", 0.01, 10.0),
                                           "fog_ball_glass": Goal("rel_l1", 0.01, 10.0)}
    assert "fog_ball_glass" in SIZES["fog"]["scenes"]
    assert not SIZES["smoke"]["beam_goals"] and "speed_goals" not in SIZES["smoke"]


def verdicts(results):
    summaries = {res.name: summarize(res.runs) for res in results}
    return (cross_check_verdicts(results), beam_goal_results(results, summaries),
            speed_goal_results(results, summaries))


def test_speed_goal_met_and_unmet():
    c, b, s = verdicts([fog_scene(photon_factor=12.0)])
    assert b == [] and [(g.scene, g.met, g.text, g.least) for g in s] == [("glass_sphere_fog", True, "12", 10.0)]
    assert exit_status(c, b, s) == EXIT_OK
    c, b, s = verdicts([fog_scene(photon_factor=8.0)])
    assert [(g.met, g.text) for g in s] == [(False, "8")]
    assert exit_status(c, b, s) == EXIT_SPEED_GOAL


def test_speed_goal_not_measurable_when_the_baker_never_reaches_one_percent():
    # The baker's error levels off at 2%: no time at 1%, the goal is unmet (exit 4), text "—".
    c, b, s = verdicts([fog_scene(photon_factor=12.0, baker_points=[(1.0, 0.1), (2.0, 0.05), (4.0, 0.02), (8.0, 0.02)])])
    assert [(g.met, g.text) for g in s] == [(False, "—")]
    assert exit_status(c, b, s) == EXIT_SPEED_GOAL


def test_beam_goal_met_and_unmet():
    c, b, s = verdicts([full_scene("glass_sphere", 6.0), full_scene("ring", 8.0)])
    assert [(g.scene, g.met, g.text) for g in b] == [("glass_sphere", True, "6"), ("ring", True, "8")]
    assert s == [] and exit_status(c, b, s) == EXIT_OK
    c, b, s = verdicts([full_scene("glass_sphere", 6.0), full_scene("ring", 3.0)])
    assert [(g.scene, g.met, g.text) for g in b] == [("glass_sphere", True, "6"), ("ring", False, "3")]
    assert exit_status(c, b, s) == EXIT_BEAM_GOAL


def test_beam_goal_not_measurable_is_undetermined():
    # The uniform series stalls at 5% (its last segment, order 1/2, would need 25x its beams to reach
    # 1%: no extrapolation): not reached, so uniform / adaptive is only a lower bound, 4000 / 1000,
    # below the goal: undetermined, which does not fail the run.
    uniform = [(0.25, 0.2), (1.0, 0.1), (4.0, 0.05)]
    c, b, s = verdicts([full_scene("ring", 1.0, uniform_errors=uniform)])
    assert [(g.met, g.text) for g in b] == [(None, ">= 4")]
    assert exit_status(c, b, s) == EXIT_OK
    # A lower bound at or above the goal decides it: met.
    uniform = [(0.25, 0.2), (2.0, 0.1), (8.0, 0.05)]
    c, b, s = verdicts([full_scene("ring", 1.0, uniform_errors=uniform)])
    assert [(g.met, g.text) for g in b] == [(True, ">= 8")]


def test_beam_goal_uses_the_extrapolation():
    # The uniform series ends at 2% at 4000 beams with order 1 (error = 80 / beams): 1% at 8000,
    # 2x its last run, extrapolated: ratio ≈ 8, met.
    uniform = [(n / 1000.0, 80.0 / n) for n in (1000, 2000, 4000)]
    c, b, s = verdicts([full_scene("ring", 1.0, uniform_errors=uniform)])
    assert [(g.met, g.text) for g in b] == [(True, "≈ 8")]


def test_scenes_without_goals_give_no_verdicts():
    c, b, s = verdicts([full_scene("pool", 1.0)])
    assert b == [] and s == []


def test_cross_check_beyond_tolerance_wins_over_an_unmet_goal():
    bad = full_scene("ring", 3.0, checks=[("photons N=1e8", 0.01), ("bake res=2048", 0.07)])
    c, b, s = verdicts([full_scene("glass_sphere", 6.0), bad])
    assert [(v.scene, v.what, v.within) for v in c] == [("glass_sphere", "photons N=1e8", True),
                                                        ("ring", "photons N=1e8", True),
                                                        ("ring", "bake res=2048", False)]
    assert [g.met for g in b] == [True, False]
    assert exit_status(c, b, s) == EXIT_CROSS_CHECK
    assert failure_messages(c, b, s) == [
        "FAIL: ring: reference cross-check bake res=2048 disagrees by 0.0700 rel L1, beyond the tolerance 0.06"]
