"""The outputs of a run: bench.csv and bench_runs.csv, one log-log plot of error against time per
scene, and the Markdown report (benchmarks.md)."""

from __future__ import annotations

import csv
import datetime
import json
import os
from typing import Any, Dict, List, Optional, Tuple

from .config import BEAMS_TO_ERROR, ERROR_KEYS, MAX_EXTRAPOLATION, SIZES, TARGETS, TIME_TO_ERROR
from .goals import beam_goal_results, speed_goal_results
from .metrics import beam_ratio, best_baker, format_beams, format_ratio, format_time, series_beams_to_error, \
    times_to_error
from .running import SceneResult
from .scenes import photon_label, setting_label


CSV_FIELDS = ["scene", "estimator", "label", "light_image_resolution", "photons", "settings", "repeats",
              "time_s", "time_s_min", "time_s_max", "wall_s", "peak_rss_mib", "work", "active_voxels"] + ERROR_KEYS
RUN_FIELDS = ["scene", "estimator", "label", "light_image_resolution", "photons", "settings", "repeat",
              "time_s", "wall_s", "peak_rss_mib", "work", "active_voxels"] + ERROR_KEYS


def write_csv(path: str, rows: List[Dict[str, Any]], fields: List[str]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("%.6g" % v if isinstance(v, float) else v) for k, v in r.items()})


ESTIMATOR_STYLE = {"baker-adaptive": ("tab:blue", "o", "caustic-bake, adaptive light image"),
                   "baker-uniform": ("tab:green", "^", "caustic-bake, uniform light image"),
                   "photons": ("tab:orange", "s", "caustic-photons (photon track length)")}
FALLBACK_COLOURS = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def estimator_style(est: str, i: int) -> Tuple[str, str, str]:
    if est in ESTIMATOR_STYLE:
        return ESTIMATOR_STYLE[est]
    return (FALLBACK_COLOURS[i % len(FALLBACK_COLOURS)], "D", "caustic-bake, " + est.split("-", 1)[-1])


def point_label(row: Dict[str, Any]) -> str:
    if row["estimator"] == "photons":
        return row["label"][2:]
    try:
        settings = json.loads(row["settings"])
    except ValueError:
        return row["label"]
    if row["estimator"] == "baker-adaptive" and "light_image_max_level" in settings:
        return "L%s" % settings["light_image_max_level"]
    if row["estimator"] == "baker-uniform" and "light_image_resolution" in settings:
        return str(settings["light_image_resolution"])
    return row["label"]


def plot_scene(result: SceneResult, rows: List[Dict[str, Any]], estimators: List[str], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 6.2), dpi=110)
    for i, est in enumerate(estimators):
        colour, marker, name = estimator_style(est, i)
        rs = sorted((r for r in rows if r["estimator"] == est and r["rel_l1"]), key=lambda r: r["time_s"])
        if not rs:
            continue
        t = [r["time_s"] for r in rs]
        ax.loglog(t, [r["rel_l1"] for r in rs], "-", color=colour, marker=marker, label=name + ": rel. L1")
        ax.loglog(t, [r["rel_rmse"] for r in rs], "--", color=colour, marker=marker, markersize=3, alpha=0.5,
                  label=name + ": rel. RMSE")
        for r in rs:
            ax.annotate(point_label(r), (r["time_s"], r["rel_l1"]), textcoords="offset points", xytext=(4, 3),
                        fontsize=6.5, color=colour)
    floor = max((c.errors["rel_l1"] for c in result.checks), default=0.0)
    for target in TARGETS:
        ax.axhline(target, color="grey", linewidth=0.6, linestyle=":")
    if floor > 0:
        ylo = min(ax.get_ylim()[0], floor / 2)
        ax.axhspan(ylo, floor, color="grey", alpha=0.12, linewidth=0,
                   label="below the reference's cross-check disagreement (rel. L1)")
        ax.set_ylim(bottom=ylo)
    ax.set_xlabel("estimator time (s, median of %d)" % max(r["repeats"] for r in rows))
    ax.set_ylabel("error of the fluence grid against the reference")
    ax.set_title("%s — reference: %s" % (result.name, result.reference), fontsize=9)
    ax.grid(True, which="both", linewidth=0.3, alpha=0.5)
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def cross_check_floor(res: SceneResult, metric: str) -> float:
    """The largest disagreement of the scene's reference cross-checks in `metric`: targets below it
    are not resolved (marked † in the report)."""
    return max((c.errors[metric] for c in res.checks if c.errors.get(metric) is not None), default=0.0)


def markdown(results: List[SceneResult], summaries: Dict[str, List[Dict[str, Any]]], estimators: List[str],
             command: str, size: str, repeats: Optional[int], threads: int, machine: Dict[str, Any],
             plot_dir_rel: str, elapsed: float) -> str:
    out = []
    out.append("# Benchmarks: run time against error")
    out.append("")
    out.append("Generated by `tools/bench` (do not edit by hand; see the README's Benchmarks section). Command:")
    out.append("")
    out.append("    " + command)
    out.append("")
    counts = [(res.name, max(r["repeat"] for r in res.runs) + 1) for res in results if res.runs]
    if len({c for _, c in counts}) == 1:
        repeats_text = "%d repeat(s)" % counts[0][1]
    else:
        repeats_text = "repeats " + ", ".join("%s %d" % nc for nc in counts)
    out.append("* date: %s; size `%s`, %s, medians reported; threads: %s; total %.0f s"
               % (datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), size, repeats_text,
                  threads if threads else "all cores", elapsed))
    out.append("* machine: %s, %s cores, %s, %s; commit %s"
               % (machine["cpu"], machine["cores"], machine["memory"], machine["os"], machine["commit"] or "unknown"))
    def ladders(cfg):
        series = "; ".join("`baker-%s`: %s" % (s, ", ".join(setting_label(x) for x in cfg["baker"][s]))
                           for s in cfg["baker"])
        return "%s; photon counts %s" % (series, ", ".join(photon_label(n)[2:] for n in cfg["photons"]))
    per_scene = len({json.dumps([r.config["baker"], r.config["photons"]], sort_keys=True) for r in results}) > 1
    out.append("* estimators: `caustic-bake` (light beams, the paper) and `caustic-photons` (photons emitted "
               "toward the specular objects' bounding cones with Owen-scrambled Sobol points, Russian roulette at "
               "dielectrics, track-length deposition into the same box-filtered voxels and narrow band); ladders: %s"
               % ("per scene, under Runs" if per_scene or not results else ladders(results[0].config)))
    out.append("* time: the estimator's own time from its `--stats` (tracing, rasterizing or depositing, merging; "
               "scene loading and file output excluded); `wall` is the whole process")
    out.append("* error: fluence grid against the reference over the union of active voxels: relative L1 = "
               "Σ|a−b|/Σ|b| (fluence-weighted), relative RMSE = √(Σ(a−b)²/Σb²), relative max = max|a−b|/max|b|, "
               "bias = Σa/Σb − 1; *near receivers*: the same over the voxels within one voxel of a diffuse "
               "surface (those a surface lookup reads); *image*: the same over the pixels and RGB channels of "
               "`caustic-render --no-direct` images (%dx%d, %d spp: the same camera rays for every run) of the run's "
               "grids against those of the reference bake's grids (also for the analytic reference, which has no "
               "grids to render)" % (SIZES[size]["image"]["width"], SIZES[size]["image"]["height"],
                                      SIZES[size]["image"]["spp"]))
    out.append("")
    out.append("## References")
    out.append("")
    out.append("A reference is only as good as its cross-check: errors below the disagreement are not resolved "
               "(marked † below).")
    out.append("")
    out.append("| scene | reference | cross-check | rel. L1 | rel. RMSE | rel. max | bias | rel. L1 near receivers "
               "| image rel. L1 | tolerance (rel. L1) | |")
    out.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for res in results:
        for c in res.checks:
            e = c.errors
            ok = e["rel_l1"] <= res.tolerance
            img = "%.4f" % e["image_rel_l1"] if e.get("image_rel_l1") is not None else "—"
            out.append("| %s | %s | %s | %.4f | %.4f | %.4f | %+.4f | %.4f | %s | %.3g | %s |"
                       % (res.name, res.reference, c.what, e["rel_l1"], e["rel_rmse"], e["rel_max"],
                          e["rel_bias"], e["rel_l1_surface"], img, res.tolerance, "ok" if ok else "**FAIL**"))
    out.append("")
    out.append("## Time to error")
    out.append("")
    out.append("Interpolated on the log-log curve of the median runs (its lower envelope); `<=` when the cheapest "
               "run of the ladder is already below; ratio = photon time / baker time (how many times faster the "
               "baker is). † target below the reference's cross-check disagreement.")
    out.append("")
    header = "| scene | metric | target | " + " | ".join(estimators) + " | photons / best baker |"
    out.append(header)
    out.append("|" + " --- |" * (len(estimators) + 4))
    for res in results:
        rows = summaries[res.name]
        for metric, mname in TIME_TO_ERROR:
            floor = cross_check_floor(res, metric)
            for target in TARGETS:
                tt = times_to_error(rows, estimators, metric, target)
                out.append("| %s | %s | %g%%%s | %s | %s |"
                           % (res.name, mname, target * 100, " †" if target < floor else "",
                              " | ".join(format_time(tt[e]) for e in estimators),
                              format_ratio(best_baker(tt), tt["photons"])))
    speed = speed_goal_results(results, summaries)
    if speed:
        out.append("")
        out.append("Goals (an unmet goal fails the run):")
        out.append("")
        for g in speed:
            status = {True: "met", False: "**UNMET**", None: "undetermined (only a bound on the ratio)"}[g.met]
            out.append("* %s, %s %g%%: photons / baker = %s, goal >= %g: %s"
                       % (g.scene, g.metric, g.target * 100, g.text, g.least, status))
    out.append("")
    out.append("## Beams to error: adaptive against uniform light image")
    out.append("")
    out.append("Beams each baker series needs to reach the target, interpolated on its log-log curve of error "
               "against beams (lower envelope); ≈: extrapolated along the series' last segment (its measured "
               "convergence order) by at most %gx in beams. Ratio = uniform beams / adaptive beams at equal "
               "error (the issue's goal: at least 5 on glass_sphere and ring at 1%% rel. L1). † target below the "
               "reference's cross-check disagreement." % MAX_EXTRAPOLATION)
    out.append("")
    out.append("| scene | metric | target | baker-adaptive (beams) | baker-uniform (beams) | uniform / adaptive |")
    out.append("| --- | --- | --- | --- | --- | --- |")
    for res in results:
        rows = summaries[res.name]
        if not any(r["estimator"] == "baker-uniform" for r in rows) or not any(r["estimator"] == "baker-adaptive" for r in rows):
            continue
        for metric, mname in BEAMS_TO_ERROR:
            floor = cross_check_floor(res, metric)
            for target in TARGETS:
                per = series_beams_to_error(rows, metric, target)
                out.append("| %s | %s | %g%%%s | %s | %s | %s |"
                           % (res.name, mname, target * 100, " †" if target < floor else "",
                              format_beams(per["baker-adaptive"]), format_beams(per["baker-uniform"]),
                              beam_ratio(per["baker-uniform"], per["baker-adaptive"]).text))
    goals = beam_goal_results(results, summaries)
    if goals:
        out.append("")
        out.append("Goals (an unmet goal fails the run):")
        out.append("")
        for g in goals:
            status = {True: "met", False: "**UNMET**", None: "undetermined (the ratio's bounds straddle the goal)"}[g.met]
            out.append("* %s, %s %g%%: uniform / adaptive = %s, goal >= %g: %s"
                       % (g.scene, g.metric, g.target * 100, g.text, g.least, status))
    out.append("")
    out.append("## Runs")
    for res in results:
        rows = summaries[res.name]
        out.append("")
        out.append("### %s" % res.name)
        out.append("")
        extra = (" (bake overrides: `%s`)" % json.dumps(res.bake, sort_keys=True)) if res.bake else ""
        out.append("Reference: %s%s." % (res.reference, extra))
        if per_scene:
            out.append("")
            out.append("Ladders: %s." % ladders(res.config))
        out.append("")
        out.append("![%s: error against time](%s)" % (res.name, os.path.join(plot_dir_rel, res.name + ".png")))
        out.append("")
        out.append("| estimator | setting | time (s) | wall (s) | peak memory (MiB) | beams / photons | active voxels "
                   "| rel. L1 | rel. RMSE | rel. max | bias | rel. L1 near receivers | image rel. L1 | image rel. RMSE |")
        out.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            # Image metrics are None where the reference render is black (no relative error).
            img = ["%.4f" % r[k] if r[k] is not None else "—" for k in ("image_rel_l1", "image_rel_rmse")]
            out.append("| %s | %s | %.3g | %.3g | %.0f | %d | %d | %.4f | %.4f | %.4f | %+.4f | %.4f | %s | %s |"
                       % (r["estimator"], r["label"], r["time_s"], r["wall_s"], r["peak_rss_mib"], r["work"],
                          r["active_voxels"], r["rel_l1"], r["rel_rmse"], r["rel_max"], r["rel_bias"],
                          r["rel_l1_surface"], img[0], img[1]))
    out.append("")
    return "\n".join(out)
