"""tools/bench's command line: parses the options, runs the scenes, writes the outputs and returns
the exit status (goals.exit_status; 2 when the run cannot finish)."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import time
from typing import List

from . import goals
from .config import DEFAULT_SCENES, REPO, SIZES, estimator_names
from .metrics import summarize
from .report import CSV_FIELDS, RUN_FIELDS, markdown, plot_scene, write_csv
from .running import BenchError, Programs, log, machine_info, run_scene
from .scenes import scene_name, scene_path

DESCRIPTION = "tools/bench: run time against error, caustic-bake against a photon baseline."


def run_temporal_size(args, command: str, out: str, docs: str, work: str, t0: float) -> int:
    """tools/bench --size temporal: writes benchmarks_temporal.md (and .json) into --docs (default
    docs/); exit status 0 when every goal is met (the baker changes no voxel that nothing moving
    reaches; incremental frames are their full bakes byte for byte and cost at most 25% of them),
    5 if one is not."""
    from . import temporal
    try:
        progs = Programs(os.path.abspath(args.bin), args.threads)
        result = temporal.run_temporal(progs, work, log)
        result["incremental"] = temporal.run_incremental(progs, work, os.path.join(REPO, "data", "scenes"), log)
    except ImportError as e:
        log("error: %s (install python3-numpy and python3-openvdb, e.g. with tools/setup)" % e)
        return goals.EXIT_ERROR
    except BenchError as e:
        log("error: %s" % e)
        return goals.EXIT_ERROR
    if args.docs is None:
        docs = os.path.join(REPO, "docs")
    elapsed = time.perf_counter() - t0
    md = temporal.markdown(result, command, machine_info(), elapsed)
    for folder in {docs, out}:
        with open(os.path.join(folder, "benchmarks_temporal.md"), "w") as f:
            f.write(md)
    with open(os.path.join(out, "temporal.json"), "w") as f:
        json.dump(result, f, indent=1)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    log("wrote %s in %.0f s" % (os.path.join(docs, "benchmarks_temporal.md"), elapsed))
    unmet = []
    if not temporal.baker_is_stable(result):
        unmet.append("the baker changed voxels that nothing moving reaches")
    if not temporal.incremental_is_exact(result["incremental"]):
        unmet.append("an incremental frame differs from its full bake")
    if not temporal.incremental_is_fast(result["incremental"]):
        unmet.append("an incremental frame costs %.2f of a full bake (goal %.2f)" % (
            result["incremental"]["median_ratio"], result["incremental"]["goal"]))
    for u in unmet:
        log("goal not met: %s (benchmarks_temporal.md)" % u)
    return goals.EXIT_TEMPORAL_GOAL if unmet else goals.EXIT_OK


def main(argv: List[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/bench", description=DESCRIPTION,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", choices=sorted(SIZES) + ["temporal"], default="full",
                    help="smoke: small and quick (docs into --out); fog: the participating-media benchmark (docs into --out); dispersion: the prism benchmark (docs into --out); temporal: frame-to-frame stability of what does not move, baker and photons (docs/benchmarks_temporal.md; tools/caustic_bench/temporal.py); full: the documented benchmark (default)")
    ap.add_argument("--out", default=None, help="output folder (default out/bench, or out/bench-SIZE)")
    ap.add_argument("--scenes", default=None,
                    help="comma-separated scene names in data/scenes/ or paths to scene files (default: the size's "
                         "scenes; %s at full and smoke size)" % ",".join(DEFAULT_SCENES))
    ap.add_argument("--repeats", type=int, default=None,
                    help="runs per setting (default: the size's, or the scene's where it has its own; 1 smoke, 3 full)")
    ap.add_argument("--bin", default=os.path.join(REPO, "build"), help="build folder (default build/)")
    ap.add_argument("--threads", type=int, default=0, help="threads for every program (default 0: all cores)")
    ap.add_argument("--docs", default=None,
                    help="where benchmarks.md goes (default: docs/ at full size, the --out folder at smoke size)")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder (scenes, references)")
    args = ap.parse_args(argv)
    command = "tools/bench " + " ".join(shlex.quote(a) for a in argv) if argv else "tools/bench"

    size = args.size
    repeats = args.repeats
    if repeats is not None and repeats < 1:
        ap.error("--repeats must be >= 1")
    out = os.path.abspath(args.out or os.path.join(REPO, "out", "bench" if size == "full" else "bench-" + size))
    docs = os.path.abspath(args.docs) if args.docs else (os.path.join(REPO, "docs") if size == "full" else out)
    os.makedirs(out, exist_ok=True)
    os.makedirs(docs, exist_ok=True)
    work = os.path.join(out, "work")
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)

    t0 = time.perf_counter()
    if size == "temporal":
        return run_temporal_size(args, command, out, docs, work, t0)
    try:
        import matplotlib  # noqa: F401  (fail before hours of runs)
        progs = Programs(os.path.abspath(args.bin), args.threads)
        scenes = [s for s in (args.scenes or ",".join(SIZES[size].get("default_scenes", DEFAULT_SCENES))).split(",") if s]
        for s in scenes:
            if not os.path.isfile(scene_path(s)):
                raise BenchError("scene %s not found (%s)" % (s, scene_path(s)))
        results, summaries, all_runs, all_rows = [], {}, [], []
        for s in scenes:
            res = run_scene(progs, scene_name(s), scene_path(s), size, repeats, work)
            results.append(res)
            rows = summarize(res.runs)
            summaries[res.name] = rows
            all_runs += res.runs
            all_rows += rows
    except ImportError as e:
        log("error: %s (install python3-numpy and python3-matplotlib, e.g. with tools/setup)" % e)
        return goals.EXIT_ERROR
    except BenchError as e:
        log("error: %s" % e)
        return goals.EXIT_ERROR

    write_csv(os.path.join(out, "bench.csv"), all_rows, CSV_FIELDS)
    write_csv(os.path.join(out, "bench_runs.csv"), all_runs, RUN_FIELDS)
    plot_dir = os.path.join(docs, "benchmarks") if docs != out else out
    os.makedirs(plot_dir, exist_ok=True)
    for res in results:
        plot_scene(res, summaries[res.name], estimator_names([res.config]), os.path.join(out, res.name + ".png"))
        if plot_dir != out:
            shutil.copyfile(os.path.join(out, res.name + ".png"), os.path.join(plot_dir, res.name + ".png"))
    elapsed = time.perf_counter() - t0
    md = markdown(results, summaries, estimator_names([res.config for res in results]), command, size, repeats, args.threads, machine_info(),
                  os.path.relpath(plot_dir, docs), elapsed)
    with open(os.path.join(docs, "benchmarks.md"), "w") as f:
        f.write(md)
    if docs != out:
        with open(os.path.join(out, "benchmarks.md"), "w") as f:
            f.write(md)
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    log("wrote %s, %s, %s and %d plot(s) in %.0f s"
        % (os.path.join(out, "bench.csv"), os.path.join(out, "bench_runs.csv"), os.path.join(docs, "benchmarks.md"),
           len(results), elapsed))

    cross_checks = goals.cross_check_verdicts(results)
    beam_goals = goals.beam_goal_results(results, summaries)
    speed_goals = goals.speed_goal_results(results, summaries)
    for line in goals.failure_messages(cross_checks, beam_goals, speed_goals):
        log(line)
    return goals.exit_status(cross_checks, beam_goals, speed_goals)
