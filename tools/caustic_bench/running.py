"""Running the programs: Programs invokes caustic-bake, caustic-photons, caustic-compare and
caustic-render and reads their --stats and --json; run_scene runs one scene's references,
cross-checks and ladders into a SceneResult; machine_info describes the machine for the report."""

from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional

from .config import ERROR_KEYS, REPO, RUN_TIMEOUT_S, scene_config
from .scenes import photon_label, setting_label, write_scene


def log(msg: str) -> None:
    print("bench: " + msg, file=sys.stderr, flush=True)


class BenchError(Exception):
    """The run cannot go on (a program is missing, fails or times out; a scene is not found):
    tools/bench exits with status 2 (goals.EXIT_ERROR)."""


@dataclass
class CrossCheck:
    """One cross-check of a scene's reference: what was checked and its errors against the
    reference (caustic-compare's keys, ERROR_KEYS where measured)."""
    what: str
    errors: Dict[str, Any]


@dataclass
class SceneResult:
    """Everything run_scene measured on one scene."""
    name: str
    reference: str                     # what the reference is, for the report
    checks: List[CrossCheck]
    tolerance: float                   # the largest rel. L1 a cross-check may disagree by
    config: Dict[str, Any]             # config.scene_config(size, name)
    reference_bake: Dict[str, Any]     # the reference bake's run (Programs.run_bake)
    reference_photons: Dict[str, Any]  # the cross-check photons' run (Programs.run_photons)
    runs: List[Dict[str, Any]]         # every ladder run, keyed by report.RUN_FIELDS
    bake: Dict[str, Any]               # the size's bake overrides


class Programs:
    """The four programs of a build folder, run with `threads` threads (0: all cores)."""

    def __init__(self, build_dir: str, threads: int):
        self.bake = os.path.join(build_dir, "bake", "caustic-bake")
        self.photons = os.path.join(build_dir, "bench", "caustic-photons")
        self.compare = os.path.join(build_dir, "bench", "caustic-compare")
        self.render = os.path.join(build_dir, "render", "caustic-render")
        self.threads = threads
        for p in (self.bake, self.photons, self.compare, self.render):
            if not os.access(p, os.X_OK):
                raise BenchError("%s is missing: build the project first (tools/setup, or cmake --build %s)"
                                 % (p, build_dir))

    @staticmethod
    def run(cmd, what):
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise BenchError("%s: timed out after %d s: %s" % (what, RUN_TIMEOUT_S, shlex.join(cmd)))
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise BenchError("%s failed (exit %d): %s\n%s" % (what, proc.returncode, shlex.join(cmd),
                                                            proc.stderr.strip()))
        return proc, wall

    def run_bake(self, scene_json, vdb, stats):
        cmd = [self.bake, scene_json, "-o", vdb, "--stats", stats, "--quiet", "--threads", str(self.threads)]
        _, wall = self.run(cmd, "caustic-bake")
        with open(stats) as f:
            s = json.load(f)
        return {"time_s": s["seconds"], "wall_s": wall, "peak_rss_bytes": s.get("peak_rss_bytes", 0),
                "work": s.get("beams", 0), "active_voxels": s.get("active_voxels", 0)}

    def run_photons(self, scene_json, vdb, stats, photons, seed):
        cmd = [self.photons, scene_json, "-o", vdb, "--stats", stats, "--photons", str(photons),
               "--seed", str(seed), "--quiet", "--threads", str(self.threads)]
        _, wall = self.run(cmd, "caustic-photons")
        with open(stats) as f:
            s = json.load(f)
        return {"time_s": s["seconds"], "wall_s": wall, "peak_rss_bytes": s.get("peak_rss_bytes", 0),
                "work": s.get("photons", photons), "active_voxels": s.get("active_voxels", 0)}

    def compare_grids(self, test_vdb, reference_vdb, scene_json):
        """Errors over all active voxels, and over the voxels within one voxel of a receiver
        (`*_surface`: what a surface lookup reads)."""
        proc, _ = self.run([self.compare, test_vdb, reference_vdb, "--json", "--region-scene", scene_json,
                            "--within", "1"], "caustic-compare")
        j = json.loads(proc.stdout)
        for k in ("rel_l1", "rel_rmse", "rel_max", "rel_bias"):
            j[k + "_surface"] = j["region"][k]
        return j

    def render_caustics(self, scene_json, vdb, exr, image):
        """The caustics alone (--no-direct), as seen by the scene's camera, at the bench's size."""
        self.run([self.render, scene_json, "--caustics", vdb, "-o", exr, "--no-direct", "--spp", str(image["spp"]),
                  "--width", str(image["width"]), "--height", str(image["height"]), "--quiet",
                  "--threads", str(self.threads)], "caustic-render")
        return exr

    def compare_images(self, test_exr, reference_exr):
        proc, _ = self.run([self.compare, "--images", test_exr, reference_exr, "--json"], "caustic-compare --images")
        j = json.loads(proc.stdout)
        return {"image_" + k: j[k] for k in ("rel_l1", "rel_rmse", "rel_max", "rel_bias")}

    def errors(self, test_vdb, reference_vdb, scene_json, reference_exr, image):
        """Grid errors (compare_grids) and image errors of one run's grids; removes its image."""
        err = self.compare_grids(test_vdb, reference_vdb, scene_json)
        exr = test_vdb + ".exr"
        err.update(self.compare_images(self.render_caustics(scene_json, test_vdb, exr, image), reference_exr))
        os.remove(exr)
        return err

    def analytic_reference(self, scene_json, out_vdb, samples):
        """Writes the analytic flat-mirror reference; None if the scene has none."""
        cmd = [self.compare, "--analytic-mirror", scene_json, "--write-reference", out_vdb,
               "--samples", str(samples), "--threads", str(self.threads)]
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              timeout=RUN_TIMEOUT_S)
        if proc.returncode == 0:
            return out_vdb
        if "no analytic flat-mirror reference" in proc.stderr:
            return None
        raise BenchError("caustic-compare --analytic-mirror failed (exit %d): %s\n%s"
                         % (proc.returncode, shlex.join(cmd), proc.stderr.strip()))


def run_scene(progs: "Programs", name: str, src: str, size: str, repeats: Optional[int],
              work: str) -> SceneResult:
    """repeats: runs per setting, or None for the scene's configured count."""
    cfg = scene_config(size, name)
    if repeats is None:
        repeats = cfg["repeats"]
    base = dict(cfg["bake"])
    folder = os.path.join(work, name)
    os.makedirs(folder, exist_ok=True)
    t_scene = time.perf_counter()

    # 1. References.
    ref_json = write_scene(src, dict(base, **cfg["reference_bake"]), os.path.join(folder, "reference_bake.json"))
    ref_bake_vdb = os.path.join(folder, "reference_bake.vdb")
    log("%s: reference bake %s" % (name, setting_label(cfg["reference_bake"])))
    ref_bake_run = progs.run_bake(ref_json, ref_bake_vdb, os.path.join(folder, "reference_bake.stats.json"))
    log("%s: reference photons %s" % (name, photon_label(cfg["reference_photons"])))
    ref_ph_vdb = os.path.join(folder, "reference_photons.vdb")
    base_json = write_scene(src, base, os.path.join(folder, "photons.json"))
    ref_ph_run = progs.run_photons(base_json, ref_ph_vdb, os.path.join(folder, "reference_photons.stats.json"),
                                   cfg["reference_photons"], seed=1000003)
    analytic = progs.analytic_reference(base_json, os.path.join(folder, "reference_analytic.vdb"),
                                        cfg["mirror_samples"])
    # The image reference renders the reference bake's grids in every scene (the analytic reference
    # has the fluence only, no RGB fluence or flux for the renderer's lookup).
    image = cfg["image"]
    ref_exr = progs.render_caustics(base_json, ref_bake_vdb, os.path.join(folder, "reference_bake.exr"), image)
    checks: List[CrossCheck] = []
    if analytic:
        reference = analytic
        ref_kind = "analytic (image source, %d^3 Halton points per voxel)" % cfg["mirror_samples"]
        checks.append(CrossCheck("bake " + setting_label(cfg["reference_bake"]),
                                 progs.compare_grids(ref_bake_vdb, analytic, base_json)))
        checks.append(CrossCheck("photons " + photon_label(cfg["reference_photons"]),
                                 progs.errors(ref_ph_vdb, analytic, base_json, ref_exr, image)))
    else:
        reference = ref_bake_vdb
        ref_kind = "bake %s (%.3g s)" % (setting_label(cfg["reference_bake"]), ref_bake_run["time_s"])
        checks.append(CrossCheck("photons " + photon_label(cfg["reference_photons"]),
                                 progs.errors(ref_ph_vdb, ref_bake_vdb, base_json, ref_exr, image)))
    tolerance = cfg["tolerance"]
    for c in checks:
        e = c.errors
        log("%s: cross-check %s vs reference: rel L1 %.4f, RMSE %.4f, max %.4f (tolerance %.3g on rel L1)"
            % (name, c.what, e["rel_l1"], e["rel_rmse"], e["rel_max"], tolerance))

    # 2. Ladders.
    runs: List[Dict[str, Any]] = []

    def record(estimator, label, settings, photons, run, err, repeat):
        runs.append(dict(scene=name, estimator=estimator, label=label, settings=json.dumps(settings, sort_keys=True),
                         light_image_resolution=settings.get("light_image_resolution", ""), photons=photons or "",
                         repeat=repeat, time_s=run["time_s"], wall_s=run["wall_s"],
                         peak_rss_mib=run["peak_rss_bytes"] / 1048576.0, work=run["work"],
                         active_voxels=run["active_voxels"], **{k: err[k] for k in ERROR_KEYS}))

    i = 0
    for series, settings_list in cfg["baker"].items():
        for settings in settings_list:
            sj = write_scene(src, dict(base, **settings), os.path.join(folder, "bake_%d.json" % i))
            for r in range(repeats):
                vdb = os.path.join(folder, "bake_%d_%d.vdb" % (i, r))
                run = progs.run_bake(sj, vdb, vdb + ".stats.json")
                err = progs.errors(vdb, reference, base_json, ref_exr, image)
                os.remove(vdb)
                record("baker-" + series, setting_label(settings), settings, None, run, err, r)
            i += 1
            last = runs[-1]
            log("%s: baker %-8s %-18s %8.3f s  rel L1 %.4f" % (name, series, last["label"], last["time_s"], last["rel_l1"]))
    for n in cfg["photons"]:
        for r in range(repeats):
            vdb = os.path.join(folder, "photons_%d_%d.vdb" % (n, r))
            run = progs.run_photons(base_json, vdb, vdb + ".stats.json", n, seed=r + 1)
            err = progs.errors(vdb, reference, base_json, ref_exr, image)
            os.remove(vdb)
            record("photons", photon_label(n), {}, n, run, err, r)
        last = runs[-1]
        log("%s: photons %-27s %8.3f s  rel L1 %.4f" % (name, last["label"], last["time_s"], last["rel_l1"]))
    log("%s: done in %.1f s" % (name, time.perf_counter() - t_scene))
    return SceneResult(name=name, reference=ref_kind, checks=checks, tolerance=tolerance, config=cfg,
                       reference_bake=ref_bake_run, reference_photons=ref_ph_run, runs=runs, bake=base)


def machine_info() -> Dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = ""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal"):
                    mem = "%.1f GiB" % (int(line.split()[1]) / 1048576.0)
                    break
    except OSError:
        pass
    osname = platform.platform()
    try:
        with open("/etc/os-release") as f:
            for line in f:
                if line.startswith("PRETTY_NAME="):
                    osname = line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    commit = ""
    try:
        commit = subprocess.run(["git", "-C", REPO, "rev-parse", "--short", "HEAD"], stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", REPO, "status", "--porcelain", "--untracked-files=no"],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout.strip()
        if commit and dirty:
            commit += " (with uncommitted changes)"
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory": mem, "os": osname, "commit": commit}
