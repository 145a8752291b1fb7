"""Numbers from the runs: medians over repeats (summarize), time and beams to a target error on the
log-log lower envelope (Crossing), the ratios between estimators and series at equal error, and
their text in the report."""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

from .config import ERROR_KEYS, MAX_EXTRAPOLATION

# Crossing.qualifier: how the cost at the target error was found.
INTERPOLATED = ""     # between the two runs around the crossing
AT_MOST = "<="        # the cheapest run of the ladder is already below the target
EXTRAPOLATED = "≈"    # along the series' last segment (beams_to_error only)
NOT_REACHED = None    # the target is not reached; value = the most expensive run


@dataclass(frozen=True)
class Crossing:
    """The cost (time in seconds, or beams) at which a series first reaches a target error.
    value is None only when the series has no usable run (then qualifier is None too)."""
    value: Optional[float]
    qualifier: Optional[str]

    @property
    def reached(self) -> bool:
        return self.qualifier is not NOT_REACHED


NO_RUNS = Crossing(None, NOT_REACHED)


@dataclass(frozen=True)
class RatioBounds:
    """A ratio at equal error with what is known of it: low and high bound it (None: unbounded on
    that side; both equal when it is measured), text is how the report shows it."""
    low: Optional[float]
    high: Optional[float]
    text: str


def median(values: Sequence[float]) -> Optional[float]:
    return statistics.median(values) if values else None


def summarize(runs: List[Dict[str, Any]]) -> List[Dict[str, Any]]:
    """Medians over repeats, one row per (estimator, label), in ladder order. Runs and rows are
    dicts keyed by their CSV columns (report.RUN_FIELDS, report.CSV_FIELDS)."""
    groups: Dict[Tuple[str, str], List[Dict[str, Any]]] = {}
    for r in runs:
        groups.setdefault((r["estimator"], r["label"]), []).append(r)
    rows = []
    for (est, label), rs in groups.items():
        row = {k: rs[0][k] for k in ("scene", "estimator", "label", "settings", "light_image_resolution", "photons", "work")}
        row["repeats"] = len(rs)
        for k in ["time_s", "wall_s", "peak_rss_mib", "active_voxels"] + ERROR_KEYS:
            row[k] = median([r[k] for r in rs if r[k] is not None])
        row["time_s_min"] = min(r["time_s"] for r in rs)
        row["time_s_max"] = max(r["time_s"] for r in rs)
        rows.append(row)
    return rows


def time_to_error(points: Iterable[Tuple[float, Optional[float]]], target: float) -> Crossing:
    """points: [(time, error)]. The time at which the lower envelope of the error, over runs sorted
    by time, first reaches `target`, interpolated linearly in log-log between the two runs around
    the crossing. Qualifier INTERPOLATED, AT_MOST (the cheapest run is already below), or
    NOT_REACHED (value = the most expensive run); NO_RUNS without a run of positive time and error."""
    pts = sorted((t, e) for t, e in points if t > 0 and e is not None and e > 0)
    if not pts:
        return NO_RUNS
    best = math.inf
    prev = None
    for t, e in pts:
        env = min(best, e)
        if env <= target:
            if prev is None:
                return Crossing(t, AT_MOST)
            (t0, e0), (t1, e1) = prev, (t, env)
            if e0 <= e1:
                return Crossing(t1, INTERPOLATED)
            f = (math.log(e0) - math.log(target)) / (math.log(e0) - math.log(e1))
            return Crossing(math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0))), INTERPOLATED)
        best = env
        prev = (t, env)
    return Crossing(pts[-1][0], NOT_REACHED)


def beams_to_error(points: Sequence[Tuple[float, Optional[float]]], target: float,
                   max_extrapolation: float = MAX_EXTRAPOLATION) -> Crossing:
    """points: [(beams, error)] of one series. Like time_to_error on beams, but a series whose lower
    envelope ends above the target is extrapolated along its last segment (log-log: the measured
    convergence order) when that needs at most max_extrapolation times its last beam count
    (qualifier EXTRAPOLATED); otherwise NOT_REACHED with value = the largest run."""
    c = time_to_error(points, target)
    if c.reached or c.value is None:
        return c
    env, best = [], math.inf
    for n, e in sorted((n, e) for n, e in points if n > 0 and e is not None and e > 0):
        if e < best:
            env.append((n, e))
            best = e
    if len(env) >= 2:
        (n0, e0), (n1, e1) = env[-2], env[-1]
        order = (math.log(e0) - math.log(e1)) / (math.log(n1) - math.log(n0))  # error ~ beams^-order
        # In logs: a nearly flat last segment would overflow the power.
        if order > 0 and (math.log(e1) - math.log(target)) / order <= math.log(max_extrapolation):
            return Crossing(n1 * math.exp((math.log(e1) - math.log(target)) / order), EXTRAPOLATED)
    return c


def series_points(rows: List[Dict[str, Any]], estimator: str, cost: str, metric: str) -> List[Tuple[float, float]]:
    """(cost, error) of one estimator's summary rows, where the metric exists."""
    return [(r[cost], r[metric]) for r in rows if r["estimator"] == estimator and r[metric] is not None]


def times_to_error(rows: List[Dict[str, Any]], estimators: Iterable[str], metric: str,
                   target: float) -> Dict[str, Crossing]:
    """time_to_error of each estimator (in the given order; one without rows gives NO_RUNS)."""
    return {est: time_to_error(series_points(rows, est, "time_s", metric), target) for est in estimators}


def best_baker(times: Dict[str, Crossing]) -> Crossing:
    """The fastest baker series that reaches the target (the first of equals, in the dict's
    order); NO_RUNS when none does."""
    reached = [c for est, c in times.items() if est != "photons" and c.reached]
    return min(reached, key=lambda c: c.value) if reached else NO_RUNS


def series_beams_to_error(rows: List[Dict[str, Any]], metric: str, target: float) -> Dict[str, Crossing]:
    """beams_to_error of the adaptive and the uniform baker series, keyed by estimator name."""
    return {est: beams_to_error(series_points(rows, est, "work", metric), target)
            for est in ("baker-adaptive", "baker-uniform")}


def beam_ratio(uniform: Crossing, adaptive: Crossing) -> RatioBounds:
    """Uniform beams / adaptive beams at equal error, from the two series' beams_to_error."""
    (bu, qu), (ba, qa) = (uniform.value, uniform.qualifier), (adaptive.value, adaptive.qualifier)
    if bu is None or ba is None or qa is None:
        return RatioBounds(None, None, "—")
    r = bu / ba
    low = r if qu != AT_MOST else None     # uniform '<=': it may need fewer beams than its cheapest run
    high = r if qa != AT_MOST and qu is not None else None  # uniform not reached: it needs more
    if low is not None and high is not None:
        return RatioBounds(low, high, ("≈ %.3g" % r) if EXTRAPOLATED in (qu, qa) else "%.3g" % r)
    if low is not None:
        return RatioBounds(low, None, ">= %.3g" % r)
    if high is not None:
        return RatioBounds(None, high, "<= %.3g" % r)
    return RatioBounds(None, None, "~ %.3g" % r)


def format_seconds(t: float) -> str:
    return "%.3g s" % t


def format_time(c: Crossing) -> str:
    if c.value is None:
        return "—"
    if not c.reached:
        return "not reached (> %s)" % format_seconds(c.value)
    return (c.qualifier + " " if c.qualifier else "") + format_seconds(c.value)


def format_beams(c: Crossing) -> str:
    if c.value is None:
        return "—"
    if not c.reached:
        return "not reached (> %.3g)" % c.value
    return (c.qualifier + " " if c.qualifier else "") + "%.3g" % c.value


def format_ratio(baker: Crossing, photons: Crossing) -> str:
    """Photon time / baker time at equal error as the report shows it: "—" when either is missing
    or the baker does not reach the target, "> r" when the photons do not, ">=", "<=" or "~" when
    one or both are at their ladder's cheapest run."""
    (tb, qb), (tp, qp) = (baker.value, baker.qualifier), (photons.value, photons.qualifier)
    if tb is None or tp is None or qb is None:
        return "—"
    r = tp / tb
    if qp is None:
        return "> %.3g" % r  # photons not reached within their ladder
    if qb == AT_MOST and qp == AT_MOST:
        return "~ %.3g" % r
    if qb == AT_MOST:
        return ">= %.3g" % r
    if qp == AT_MOST:
        return "<= %.3g" % r
    return "%.3g" % r
