"""Synthetic runs and scene results for the tests: no binaries are run."""

import json

from caustic_bench.config import ERROR_KEYS, scene_config
from caustic_bench.running import CrossCheck, SceneResult


def run(estimator, label, cost, rel_l1, time_s=None, repeat=0, scene="s", image_rel_l1=None):
    """One run dict with every column the report reads; `cost` is its beams or photons."""
    r = dict(scene=scene, estimator=estimator, label=label, settings=json.dumps({}), light_image_resolution="",
             photons=cost if estimator == "photons" else "", repeat=repeat,
             time_s=time_s if time_s is not None else cost / 1000.0, wall_s=1.0, peak_rss_mib=100.0, work=cost,
             active_voxels=1000)
    r.update({k: rel_l1 for k in ERROR_KEYS})
    r["image_rel_l1"] = image_rel_l1 if image_rel_l1 is not None else rel_l1
    return r


def rows(estimator, points, scene="s"):
    """Summary-style rows of one estimator from [(time_s, rel_l1)] (work = time in ms)."""
    return [run(estimator, "%s-%d" % (estimator, i), t * 1000.0, e, time_s=t, scene=scene)
            for i, (t, e) in enumerate(points)]


def scene_result(name, size, runs, checks=(), tolerance=None):
    """A SceneResult of scene `name` at `size` (its real configuration: goals included)."""
    cfg = scene_config(size, name)
    return SceneResult(name=name, reference="synthetic", checks=[CrossCheck(w, dict.fromkeys(ERROR_KEYS, e))
                                                               for w, e in checks],
                       tolerance=cfg["tolerance"] if tolerance is None else tolerance, config=cfg,
                       reference_bake={}, reference_photons={}, runs=list(runs), bake={})


def power_law(a, p, ts):
    """(t, a * t^-p) at the times ts: a straight line in log-log."""
    return [(t, a * t ** -p) for t in ts]


def fog_scene(photon_factor=None, baker_points=None):
    """glass_sphere_fog with a baker series on error = 0.1 / t (1% at t = 10 s) and photons
    error = 0.1 * photon_factor / t (1% at photon_factor * 10 s)."""
    baker = baker_points or power_law(0.1, 1.0, [1.0, 2.0, 4.0, 8.0, 16.0, 32.0])
    photons = power_law(0.1 * photon_factor, 1.0, [10.0 * 2 ** i for i in range(8)])
    runs = rows("baker-adaptive", baker, "glass_sphere_fog") + rows("photons", photons, "glass_sphere_fog")
    return scene_result("glass_sphere_fog", "fog", runs, checks=[("photons N=3e7", 0.01)])


def full_scene(name, uniform_beams_factor, checks=(("photons N=1e8", 0.01),), uniform_errors=None):
    """A full-size scene whose adaptive series reaches 1% at 1000 beams (error = 10 / beams) and
    whose uniform series reaches it at uniform_beams_factor * 1000 beams."""
    adaptive = [(n / 1000.0, 10.0 / n) for n in (250, 500, 2000, 4000)]
    k = uniform_beams_factor
    uniform = uniform_errors or [(n / 1000.0, 10.0 * k / n) for n in (250 * k, 500 * k, 2000 * k, 4000 * k)]
    runs = rows("baker-adaptive", adaptive, name) + rows("baker-uniform", uniform, name) + \
        rows("photons", power_law(0.01, 0.5, [0.5, 1.0, 2.0]), name)
    return scene_result(name, "full", runs, checks=checks)
