"""time_to_error and beams_to_error on the log-log lower envelope, ratios and their text."""

import math

import pytest

from caustic_bench.metrics import (AT_MOST, EXTRAPOLATED, INTERPOLATED, NO_RUNS, NOT_REACHED, Crossing,
                                   beam_ratio, beams_to_error, best_baker, format_beams, format_ratio,
                                   format_time, summarize, time_to_error)
from synthetic import run


def power_law(a, p, ts):
    """error = a * t^-p at the times ts: a straight line in log-log."""
    return [(t, a * t ** -p) for t in ts]


@pytest.mark.parametrize("a,p,target,expected", [
    (0.1, 1.0, 0.03, 0.1 / 0.03),               # t = a / e
    (0.2, 0.5, 0.07, (0.2 / 0.07) ** 2),        # t = (a / e)^(1/p)
    (0.05, 2.0, 0.001, (0.05 / 0.001) ** 0.5),
])
def test_time_to_error_is_exact_on_a_power_law(a, p, target, expected):
    c = time_to_error(power_law(a, p, [1.0, 2.0, 4.0, 8.0, 16.0]), target)
    assert c.qualifier == INTERPOLATED and c.reached
    assert c.value == pytest.approx(expected, rel=1e-12)


def test_time_to_error_interpolates_between_the_runs_around_the_crossing():
    # Not a power law: only the segment (2, 0.04) - (8, 0.01) matters for 2%, in logs halfway.
    c = time_to_error([(1.0, 0.5), (2.0, 0.04), (8.0, 0.01), (9.0, 0.001)], 0.02)
    assert c == Crossing(pytest.approx(4.0, rel=1e-12), INTERPOLATED)


def test_time_to_error_uses_the_lower_envelope():
    # The run at t = 2 is worse than the one at t = 1: the envelope holds 0.1 there, so the
    # crossing of 3% lies between (2, 0.1) and (4, 0.01): t = 2 * 2^(ln(0.1/0.03) / ln(10)).
    c = time_to_error([(1.0, 0.1), (2.0, 0.2), (4.0, 0.01)], 0.03)
    assert c.qualifier == INTERPOLATED
    assert c.value == pytest.approx(2.0 * 2.0 ** (math.log(0.1 / 0.03) / math.log(10.0)), rel=1e-12)
    # ... and a later run above the target does not undo a crossing already made.
    c = time_to_error([(1.0, 0.1), (2.0, 0.02), (4.0, 0.05)], 0.03)
    assert c.value == pytest.approx(2.0 ** (math.log(0.1 / 0.03) / math.log(5.0)), rel=1e-12)


def test_time_to_error_sorts_by_time_and_drops_unusable_runs():
    pts = [(8.0, 0.0125), (0.0, 1e-9), (1.0, 0.1), (3.0, None), (4.0, 0.025), (2.0, 0.05), (5.0, 0.0)]
    assert time_to_error(pts, 0.03).value == pytest.approx(0.1 / 0.03, rel=1e-12)


def test_time_to_error_cheapest_run_already_below():
    assert time_to_error([(2.0, 0.005), (4.0, 0.002)], 0.01) == Crossing(2.0, AT_MOST)


def test_time_to_error_not_reached_gives_the_most_expensive_run():
    c = time_to_error([(1.0, 0.1), (4.0, 0.02), (2.0, 0.05)], 0.01)
    assert c == Crossing(4.0, NOT_REACHED) and not c.reached


def test_time_to_error_without_usable_runs():
    assert time_to_error([], 0.01) == NO_RUNS
    assert time_to_error([(1.0, None), (0.0, 0.1), (2.0, 0.0)], 0.01) == NO_RUNS
    assert NO_RUNS.value is None and not NO_RUNS.reached


def test_beams_to_error_extrapolates_along_the_last_segment():
    # error = 1 / beams: 0.2% needs 500 beams, 2.5x the last run (within MAX_EXTRAPOLATION = 4).
    c = beams_to_error([(100, 0.01), (200, 0.005)], 0.002)
    assert c.qualifier == EXTRAPOLATED and c.value == pytest.approx(500.0, rel=1e-12)
    # order 2 (error = 100 / beams^2): 1e-5 needs sqrt(1e7) = 3162 beams, 1.58x the last.
    c = beams_to_error([(1000, 1e-4), (2000, 2.5e-5)], 1e-5)
    assert c.qualifier == EXTRAPOLATED and c.value == pytest.approx(math.sqrt(1e7), rel=1e-12)


def test_beams_to_error_does_not_extrapolate_too_far_or_uphill():
    # 0.1% would need 1000 beams: 5x the last run, beyond 4x.
    assert beams_to_error([(100, 0.01), (200, 0.005)], 0.001) == Crossing(200, NOT_REACHED)
    # ... unless the limit allows it.
    assert beams_to_error([(100, 0.01), (200, 0.005)], 0.001, max_extrapolation=6.0).value == pytest.approx(1000.0)
    # A single run has no segment; a last run worse than its predecessor is off the envelope.
    assert beams_to_error([(100, 0.01)], 0.005) == Crossing(100, NOT_REACHED)
    assert beams_to_error([(100, 0.01), (200, 0.02)], 0.005) == Crossing(200, NOT_REACHED)


def test_beams_to_error_interpolates_like_time_to_error():
    pts = power_law(0.1, 1.0, [1.0, 2.0, 4.0, 8.0])
    assert beams_to_error(pts, 0.03) == time_to_error(pts, 0.03)
    assert beams_to_error(pts, 0.5) == Crossing(1.0, AT_MOST)


@pytest.mark.parametrize("uniform,adaptive,expected", [
    (Crossing(1000, INTERPOLATED), Crossing(100, INTERPOLATED), (10.0, 10.0, "10")),
    (Crossing(1000, EXTRAPOLATED), Crossing(100, INTERPOLATED), (10.0, 10.0, "≈ 10")),
    (Crossing(1000, NOT_REACHED), Crossing(100, INTERPOLATED), (10.0, None, ">= 10")),   # uniform needs more
    (Crossing(1000, AT_MOST), Crossing(100, INTERPOLATED), (None, 10.0, "<= 10")),      # uniform may need fewer
    (Crossing(1000, INTERPOLATED), Crossing(100, AT_MOST), (10.0, None, ">= 10")),
    (Crossing(1000, AT_MOST), Crossing(100, AT_MOST), (None, None, "~ 10")),
    (Crossing(1000, INTERPOLATED), Crossing(100, NOT_REACHED), (None, None, "—")),
    (NO_RUNS, Crossing(100, INTERPOLATED), (None, None, "—")),
    (Crossing(1000, INTERPOLATED), NO_RUNS, (None, None, "—")),
])
def test_beam_ratio(uniform, adaptive, expected):
    r = beam_ratio(uniform, adaptive)
    assert (r.low, r.high, r.text) == expected


@pytest.mark.parametrize("baker,photons,text", [
    (NO_RUNS, Crossing(5.0, INTERPOLATED), "—"),                   # no baker runs
    (Crossing(0.5, INTERPOLATED), NO_RUNS, "—"),                   # no photon runs
    (Crossing(0.5, NOT_REACHED), Crossing(5.0, INTERPOLATED), "—"),  # the baker does not reach it
    (Crossing(0.5, INTERPOLATED), Crossing(5.0, NOT_REACHED), "> 10"),  # the photons do not
    (Crossing(0.5, INTERPOLATED), Crossing(5.0, INTERPOLATED), "10"),
    (Crossing(0.5, AT_MOST), Crossing(5.0, INTERPOLATED), ">= 10"),
    (Crossing(0.5, INTERPOLATED), Crossing(5.0, AT_MOST), "<= 10"),
    (Crossing(0.5, AT_MOST), Crossing(5.0, AT_MOST), "~ 10"),
    (Crossing(3.0, INTERPOLATED), Crossing(1.0, INTERPOLATED), "0.333"),
])
def test_format_ratio(baker, photons, text):
    assert format_ratio(baker, photons) == text


def test_format_time_and_beams():
    assert format_time(NO_RUNS) == "—" and format_beams(NO_RUNS) == "—"
    assert format_time(Crossing(6.1534, NOT_REACHED)) == "not reached (> 6.15 s)"
    assert format_time(Crossing(0.2841, AT_MOST)) == "<= 0.284 s"
    assert format_time(Crossing(1.8821, INTERPOLATED)) == "1.88 s"
    assert format_beams(Crossing(123456, NOT_REACHED)) == "not reached (> 1.23e+05)"
    assert format_beams(Crossing(2345.6, EXTRAPOLATED)) == "≈ 2.35e+03"
    assert format_beams(Crossing(50, INTERPOLATED)) == "50"


def test_best_baker_is_the_fastest_series_that_reaches_the_target():
    times = {"baker-adaptive": Crossing(2.0, INTERPOLATED), "baker-uniform": Crossing(1.0, NOT_REACHED),
             "baker-other": Crossing(1.5, AT_MOST), "photons": Crossing(0.1, INTERPOLATED)}
    assert best_baker(times) == Crossing(1.5, AT_MOST)
    assert best_baker({"baker-uniform": Crossing(1.0, NOT_REACHED), "photons": Crossing(0.1, INTERPOLATED)}) == NO_RUNS


def test_summarize_takes_medians_over_repeats_in_ladder_order():
    runs = [run("baker-uniform", "res=32", 100, 0.30, time_s=1.0, repeat=0),
            run("photons", "N=1e4", 10000, 0.5, time_s=9.0, repeat=0),
            run("baker-uniform", "res=32", 100, 0.10, time_s=3.0, repeat=1),
            run("baker-uniform", "res=32", 100, 0.20, time_s=2.0, repeat=2)]
    runs[0]["image_rel_l1"] = None  # a black reference render: no image error in that run
    rows = summarize(runs)
    assert [(r["estimator"], r["label"], r["repeats"]) for r in rows] == [("baker-uniform", "res=32", 3),
                                                                          ("photons", "N=1e4", 1)]
    u = rows[0]
    assert (u["time_s"], u["time_s_min"], u["time_s_max"], u["rel_l1"]) == (2.0, 1.0, 3.0, 0.2)
    assert u["image_rel_l1"] == pytest.approx(0.15)  # median of the two runs that have one
