"""The verdicts of a benchmark run and the exit status they give.

A run's outcome rests on three kinds of verdict, checked once every output is written:
  * reference cross-checks (CrossCheckVerdict): each reference against its cross-checks, relative
    L1 within the size's tolerance or beyond it;
  * beam goals (GoalVerdict, full size): uniform / adaptive beams at equal error;
  * speed goals (GoalVerdict, fog size): photon time / baker time at equal error.
A goal is met (True), unmet (False) or undetermined (None: only a bound on the ratio is known and it
does not decide); only an unmet goal fails the run. exit_status and failure_messages are pure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

from .metrics import AT_MOST, Crossing, RatioBounds, beam_ratio, best_baker, format_ratio, \
    series_beams_to_error, times_to_error

# tools/bench's exit statuses (README, "Exit status").
EXIT_OK = 0
EXIT_CROSS_CHECK = 1   # a reference cross-check beyond its tolerance (wins over 3 and 4)
EXIT_ERROR = 2         # the run could not finish (BenchError, missing module) or bad usage (argparse)
EXIT_BEAM_GOAL = 3     # an unmet beam goal (wins over 4)
EXIT_SPEED_GOAL = 4    # an unmet speed goal
EXIT_TEMPORAL_GOAL = 5  # --size temporal: a goal unmet (a voxel nothing moving reaches changed, or an
                        # incremental frame differs from its full bake or costs more than 25% of it)


@dataclass(frozen=True)
class CrossCheckVerdict:
    scene: str
    what: str          # the cross-check, e.g. "photons N=1e8"
    rel_l1: float      # its disagreement with the reference
    tolerance: float

    @property
    def within(self) -> bool:
        return self.rel_l1 <= self.tolerance  # NaN is not within


@dataclass(frozen=True)
class GoalVerdict:
    scene: str
    metric: str
    target: float
    least: float           # the goal: ratio >= least
    text: str              # the ratio as the report shows it
    met: Optional[bool]    # None: undetermined

    @property
    def unmet(self) -> bool:
        return self.met is False


def beam_met(ratio: RatioBounds, least: float) -> Optional[bool]:
    """Met when the ratio's lower bound reaches the goal, unmet when its upper bound is below it,
    otherwise undetermined (the bounds straddle the goal, or none is known)."""
    if ratio.low is not None and ratio.low >= least:
        return True
    if ratio.high is not None and ratio.high < least:
        return False
    return None


def speed_met(baker: Crossing, photons: Crossing, least: float) -> Optional[bool]:
    """photon time / baker time >= least? Unmet when the baker never reaches the target (or a
    series has no runs); undetermined when the ratio is only a bound on the wrong side."""
    if baker.value is None or photons.value is None or not baker.reached:
        return False
    r = photons.value / baker.value
    lower = not photons.reached or baker.qualifier == AT_MOST  # r is a lower bound on the ratio
    upper = photons.qualifier == AT_MOST                        # r is an upper bound
    if lower and upper:
        return None
    if lower:
        return True if r >= least else None
    if upper:
        return False if r < least else None
    return r >= least


def cross_check_verdicts(results: Sequence) -> List[CrossCheckVerdict]:
    """Every reference cross-check of every scene (running.SceneResult), in order."""
    return [CrossCheckVerdict(res.name, c.what, c.errors["rel_l1"], res.tolerance)
            for res in results for c in res.checks]


def beam_goal_results(results: Sequence, summaries: Dict[str, List[dict]]) -> List[GoalVerdict]:
    """The verdicts of the scenes' beam goals (config "beam_goals")."""
    out = []
    for res in results:
        goal = res.config["beam_goals"].get(res.name)
        if not goal:
            continue
        per = series_beams_to_error(summaries[res.name], goal.metric, goal.target)
        ratio = beam_ratio(per["baker-uniform"], per["baker-adaptive"])
        out.append(GoalVerdict(res.name, goal.metric, goal.target, goal.least, ratio.text, beam_met(ratio, goal.least)))
    return out


def speed_goal_results(results: Sequence, summaries: Dict[str, List[dict]]) -> List[GoalVerdict]:
    """The verdicts of the scenes' speed goals (config "speed_goals"): photon time / the fastest
    baker series' time at the target error."""
    out = []
    for res in results:
        goal = res.config.get("speed_goals", {}).get(res.name)
        if not goal:
            continue
        rows = summaries[res.name]
        tt = times_to_error(rows, sorted({r["estimator"] for r in rows}), goal.metric, goal.target)
        baker = best_baker(tt)
        photons = tt.get("photons", Crossing(None, None))
        out.append(GoalVerdict(res.name, goal.metric, goal.target, goal.least, format_ratio(baker, photons),
                               speed_met(baker, photons, goal.least)))
    return out


def exit_status(cross_checks: Sequence[CrossCheckVerdict], beam_goals: Sequence[GoalVerdict],
                speed_goals: Sequence[GoalVerdict]) -> int:
    """The exit status of a run that wrote its outputs: a failed cross-check (1) wins over an unmet
    beam goal (3), which wins over an unmet speed goal (4); undetermined goals do not fail."""
    if any(not c.within for c in cross_checks):
        return EXIT_CROSS_CHECK
    if any(g.unmet for g in beam_goals):
        return EXIT_BEAM_GOAL
    if any(g.unmet for g in speed_goals):
        return EXIT_SPEED_GOAL
    return EXIT_OK


def failure_messages(cross_checks: Sequence[CrossCheckVerdict], beam_goals: Sequence[GoalVerdict],
                     speed_goals: Sequence[GoalVerdict]) -> List[str]:
    """The FAIL lines for the log: those of the kind of verdict that decides exit_status only."""
    status = exit_status(cross_checks, beam_goals, speed_goals)
    if status == EXIT_CROSS_CHECK:
        return ["FAIL: %s: reference cross-check %s disagrees by %.4f rel L1, beyond the tolerance %.3g"
                % (c.scene, c.what, c.rel_l1, c.tolerance) for c in cross_checks if not c.within]
    if status == EXIT_BEAM_GOAL:
        return ["FAIL: %s: adaptive against uniform light image at %g%% %s: uniform / adaptive beams = %s, goal >= %g"
                % (g.scene, g.target * 100, g.metric, g.text, g.least) for g in beam_goals if g.unmet]
    if status == EXIT_SPEED_GOAL:
        return ["FAIL: %s: the baker against the photons at %g%% %s: photon time / baker time = %s, goal >= %g"
                % (g.scene, g.target * 100, g.metric, g.text, g.least) for g in speed_goals if g.unmet]
    return []
